#pragma once
/// \file
/// The cycle's state machine after PackML (ISA-TR88.00.02): the states and commands with the
/// codes a PLC reads and writes, which command each state accepts, and where an acting state
/// goes when its work is done. Pure: no clocks, no devices; the daemon drives it.

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "hullform/core/result.hpp"

namespace hullform::daemon {

/// PackML states with their PackTags codes (Status.StateCurrent).
enum class State : std::uint16_t {
  Undefined = 0,
  Clearing = 1,
  Stopped = 2,
  Starting = 3,
  Idle = 4,
  Suspended = 5,
  Execute = 6,
  Stopping = 7,
  Aborting = 8,
  Aborted = 9,
  Holding = 10,
  Held = 11,
  Unholding = 12,
  Suspending = 13,
  Unsuspending = 14,
  Resetting = 15,
  Completing = 16,
  Complete = 17,
};

/// PackML commands with their PackTags codes (Command.CntrlCmd).
enum class Command : std::uint16_t {
  Reset = 1,
  Start = 2,
  Stop = 3,
  Hold = 4,
  Unhold = 5,
  Suspend = 6,
  Unsuspend = 7,
  Abort = 8,
  Clear = 9,
  Complete = 10,
};

/// What Execute is doing: the phases of one iteration of the forming loop.
enum class Phase : std::uint8_t {
  None,
  Scanning,
  Comparing,
  Planning,
  Heating,
  TurningOver,
};

/// Every state, in code order (for tables and tests).
[[nodiscard]] std::span<const State> all_states();
/// Every command, in code order.
[[nodiscard]] std::span<const Command> all_commands();

/// The PackML name: "Idle", "Execute", "Held", ... (what `hullformctl status --json` shows).
[[nodiscard]] std::string_view name(State state);
/// The command's name: "Reset", "Start", ...
[[nodiscard]] std::string_view name(Command command);
/// The phase's name: "scanning", "turning-over", ...; "" for Phase::None.
[[nodiscard]] std::string_view name(Phase phase);

/// The state with this code, or nothing for a code PackML does not define.
[[nodiscard]] std::optional<State> state_from_code(std::uint16_t code);
/// The command with this code (a PLC's command register), or nothing.
[[nodiscard]] std::optional<Command> command_from_code(std::uint16_t code);
/// The command with this name, case-insensitive ("start", "Unhold"), or nothing.
[[nodiscard]] std::optional<Command> command_from_name(std::string_view name);

/// True for the states that do work and end by themselves (Resetting, Starting, Completing,
/// Holding, Unholding, Suspending, Unsuspending, Stopping, Aborting, Clearing); the others wait
/// for a command (Execute ends by itself too, through Complete or a stop rule).
[[nodiscard]] bool is_acting(State state);

/// The state `command` leads to from `from`, or nothing when `from` does not accept it.
[[nodiscard]] std::optional<State> target(State from, Command command);

/// The commands `state` accepts, in code order.
[[nodiscard]] std::span<const Command> accepted(State state);

/// Where an acting state goes once its work is done ("state complete"): Resetting -> Idle,
/// Starting -> Execute, Completing -> Complete, Holding -> Held, Unholding -> Execute,
/// Suspending -> Suspended, Unsuspending -> Execute, Stopping -> Stopped, Aborting -> Aborted,
/// Clearing -> Stopped. Nothing for a waiting state.
[[nodiscard]] std::optional<State> when_complete(State acting);

/// The state machine's current state and the rules above applied to it.
class Machine {
 public:
  /// A daemon comes up Stopped: a reset never restarts, and nothing runs before a Start.
  explicit Machine(State initial = State::Stopped) : state_(initial) {}

  [[nodiscard]] State state() const { return state_; }

  /// Applies `command`: the new state, or WrongState naming the command, the state and the
  /// commands the state accepts.
  [[nodiscard]] Result<State> apply(Command command);

  /// Ends the current acting state (its work is done). WrongState when it is not acting.
  [[nodiscard]] Result<State> complete_acting();

  /// Execute's work is done (the stop rules say so): Execute -> Completing.
  [[nodiscard]] Result<State> execute_done();

  /// An internal fault (e-stop seen, a device lost mid-pass): Abort from wherever the machine is
  /// (Aborting and Aborted stay as they are).
  State abort_on_fault();

 private:
  State state_;
};

/// "Start is not accepted in Held (accepted: Stop, Unhold, Abort)".
[[nodiscard]] std::string refusal(State state, Command command);

}  // namespace hullform::daemon
