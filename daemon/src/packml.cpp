#include "hullform/daemon/packml.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <vector>

namespace hullform::daemon {
namespace {

constexpr std::array kStates = {
    State::Undefined, State::Clearing,   State::Stopped,   State::Starting,   State::Idle,
    State::Suspended, State::Execute,    State::Stopping,  State::Aborting,   State::Aborted,
    State::Holding,   State::Held,       State::Unholding, State::Suspending, State::Unsuspending,
    State::Resetting, State::Completing, State::Complete,
};

constexpr std::array kCommands = {
    Command::Reset,   Command::Start,     Command::Stop,  Command::Hold,  Command::Unhold,
    Command::Suspend, Command::Unsuspend, Command::Abort, Command::Clear, Command::Complete,
};

struct Transition {
  State from;
  Command command;
  State to;
};

// ISA-TR88.00.02: the command transitions. Stop is accepted everywhere but in Stopping,
// Stopped, Aborting, Aborted and Clearing; Abort everywhere but in Aborting and Aborted.
constexpr std::array kTransitions = {
    Transition{State::Stopped, Command::Reset, State::Resetting},
    Transition{State::Complete, Command::Reset, State::Resetting},
    Transition{State::Idle, Command::Start, State::Starting},
    Transition{State::Execute, Command::Hold, State::Holding},
    Transition{State::Held, Command::Unhold, State::Unholding},
    Transition{State::Execute, Command::Suspend, State::Suspending},
    Transition{State::Suspended, Command::Unsuspend, State::Unsuspending},
    Transition{State::Execute, Command::Complete, State::Completing},
    Transition{State::Aborted, Command::Clear, State::Clearing},
};

constexpr std::array kCompletions = {
    Transition{State::Resetting, Command::Complete, State::Idle},
    Transition{State::Starting, Command::Complete, State::Execute},
    Transition{State::Completing, Command::Complete, State::Complete},
    Transition{State::Holding, Command::Complete, State::Held},
    Transition{State::Unholding, Command::Complete, State::Execute},
    Transition{State::Suspending, Command::Complete, State::Suspended},
    Transition{State::Unsuspending, Command::Complete, State::Execute},
    Transition{State::Stopping, Command::Complete, State::Stopped},
    Transition{State::Aborting, Command::Complete, State::Aborted},
    Transition{State::Clearing, Command::Complete, State::Stopped},
};

bool accepts_stop(State state) {
  return state != State::Stopping && state != State::Stopped && state != State::Aborting &&
         state != State::Aborted && state != State::Clearing && state != State::Undefined;
}

bool accepts_abort(State state) {
  return state != State::Aborting && state != State::Aborted && state != State::Undefined;
}

// The accepted commands of every state, built once from the rules above.
const std::vector<std::vector<Command>>& accepted_table() {
  static const std::vector<std::vector<Command>> table = [] {
    std::vector<std::vector<Command>> out(kStates.size());
    for (const State state : kStates) {
      for (const Command command : kCommands) {
        if (target(state, command)) out[static_cast<std::size_t>(state)].push_back(command);
      }
    }
    return out;
  }();
  return table;
}

bool equal_ignoring_case(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) ==
                  std::tolower(static_cast<unsigned char>(y));
         });
}

}  // namespace

std::span<const State> all_states() { return kStates; }
std::span<const Command> all_commands() { return kCommands; }

std::string_view name(State state) {
  switch (state) {
    case State::Undefined:
      return "Undefined";
    case State::Clearing:
      return "Clearing";
    case State::Stopped:
      return "Stopped";
    case State::Starting:
      return "Starting";
    case State::Idle:
      return "Idle";
    case State::Suspended:
      return "Suspended";
    case State::Execute:
      return "Execute";
    case State::Stopping:
      return "Stopping";
    case State::Aborting:
      return "Aborting";
    case State::Aborted:
      return "Aborted";
    case State::Holding:
      return "Holding";
    case State::Held:
      return "Held";
    case State::Unholding:
      return "Unholding";
    case State::Suspending:
      return "Suspending";
    case State::Unsuspending:
      return "Unsuspending";
    case State::Resetting:
      return "Resetting";
    case State::Completing:
      return "Completing";
    case State::Complete:
      return "Complete";
  }
  return "Undefined";
}

std::string_view name(Command command) {
  switch (command) {
    case Command::Reset:
      return "Reset";
    case Command::Start:
      return "Start";
    case Command::Stop:
      return "Stop";
    case Command::Hold:
      return "Hold";
    case Command::Unhold:
      return "Unhold";
    case Command::Suspend:
      return "Suspend";
    case Command::Unsuspend:
      return "Unsuspend";
    case Command::Abort:
      return "Abort";
    case Command::Clear:
      return "Clear";
    case Command::Complete:
      return "Complete";
  }
  return "?";
}

std::string_view name(Phase phase) {
  switch (phase) {
    case Phase::None:
      return "";
    case Phase::Scanning:
      return "scanning";
    case Phase::Comparing:
      return "comparing";
    case Phase::Planning:
      return "planning";
    case Phase::Heating:
      return "heating";
    case Phase::TurningOver:
      return "turning-over";
  }
  return "";
}

std::optional<State> state_from_code(std::uint16_t code) {
  if (code >= kStates.size()) return std::nullopt;
  return kStates[code];
}

std::optional<Command> command_from_code(std::uint16_t code) {
  for (const Command command : kCommands) {
    if (static_cast<std::uint16_t>(command) == code) return command;
  }
  return std::nullopt;
}

std::optional<Command> command_from_name(std::string_view text) {
  for (const Command command : kCommands) {
    if (equal_ignoring_case(name(command), text)) return command;
  }
  return std::nullopt;
}

bool is_acting(State state) { return when_complete(state).has_value(); }

std::optional<State> target(State from, Command command) {
  if (command == Command::Abort) {
    return accepts_abort(from) ? std::optional(State::Aborting) : std::nullopt;
  }
  if (command == Command::Stop) {
    return accepts_stop(from) ? std::optional(State::Stopping) : std::nullopt;
  }
  for (const Transition& transition : kTransitions) {
    if (transition.from == from && transition.command == command) return transition.to;
  }
  return std::nullopt;
}

std::span<const Command> accepted(State state) {
  return accepted_table()[static_cast<std::size_t>(state)];
}

std::optional<State> when_complete(State acting) {
  for (const Transition& completion : kCompletions) {
    if (completion.from == acting) return completion.to;
  }
  return std::nullopt;
}

std::string refusal(State state, Command command) {
  std::string out = std::string(name(command)) + " is not accepted in " + std::string(name(state));
  const auto commands = accepted(state);
  if (commands.empty()) return out + " (it accepts no command)";
  out += " (accepted: ";
  for (std::size_t i = 0; i < commands.size(); ++i) {
    if (i > 0) out += ", ";
    out += name(commands[i]);
  }
  return out + ")";
}

Result<State> Machine::apply(Command command) {
  const auto next = target(state_, command);
  if (!next) return make_error(ErrorCode::WrongState, refusal(state_, command));
  state_ = *next;
  return state_;
}

Result<State> Machine::complete_acting() {
  const auto next = when_complete(state_);
  if (!next) {
    return make_error(ErrorCode::WrongState,
                      std::string(name(state_)) + " is not an acting state: nothing to complete");
  }
  state_ = *next;
  return state_;
}

Result<State> Machine::execute_done() {
  if (state_ != State::Execute) {
    return make_error(ErrorCode::WrongState, "the cycle can only complete from Execute, not from " +
                                                 std::string(name(state_)));
  }
  state_ = State::Completing;
  return state_;
}

State Machine::abort_on_fault() {
  if (accepts_abort(state_)) state_ = State::Aborting;
  return state_;
}

}  // namespace hullform::daemon
