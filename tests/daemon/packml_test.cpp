#include "hullform/daemon/packml.hpp"

#include <gtest/gtest.h>

#include <map>
#include <queue>
#include <set>
#include <utility>

namespace hullform::daemon {
namespace {

using enum State;

// The PackML (ISA-TR88.00.02) command transitions, written out state by state from the
// standard's diagram rather than from the rules the implementation uses.
std::map<std::pair<State, Command>, State> standard_transitions() {
  std::map<std::pair<State, Command>, State> table;
  const auto add = [&](State from, Command command, State to) { table[{from, command}] = to; };
  add(Stopped, Command::Reset, Resetting);
  add(Stopped, Command::Abort, Aborting);
  add(Resetting, Command::Stop, Stopping);
  add(Resetting, Command::Abort, Aborting);
  add(Idle, Command::Start, Starting);
  add(Idle, Command::Stop, Stopping);
  add(Idle, Command::Abort, Aborting);
  add(Starting, Command::Stop, Stopping);
  add(Starting, Command::Abort, Aborting);
  add(Execute, Command::Hold, Holding);
  add(Execute, Command::Suspend, Suspending);
  add(Execute, Command::Complete, Completing);
  add(Execute, Command::Stop, Stopping);
  add(Execute, Command::Abort, Aborting);
  add(Completing, Command::Stop, Stopping);
  add(Completing, Command::Abort, Aborting);
  add(Complete, Command::Reset, Resetting);
  add(Complete, Command::Stop, Stopping);
  add(Complete, Command::Abort, Aborting);
  add(Holding, Command::Stop, Stopping);
  add(Holding, Command::Abort, Aborting);
  add(Held, Command::Unhold, Unholding);
  add(Held, Command::Stop, Stopping);
  add(Held, Command::Abort, Aborting);
  add(Unholding, Command::Stop, Stopping);
  add(Unholding, Command::Abort, Aborting);
  add(Suspending, Command::Stop, Stopping);
  add(Suspending, Command::Abort, Aborting);
  add(Suspended, Command::Unsuspend, Unsuspending);
  add(Suspended, Command::Stop, Stopping);
  add(Suspended, Command::Abort, Aborting);
  add(Unsuspending, Command::Stop, Stopping);
  add(Unsuspending, Command::Abort, Aborting);
  add(Stopping, Command::Abort, Aborting);
  add(Aborted, Command::Clear, Clearing);
  add(Clearing, Command::Abort, Aborting);
  return table;
}

TEST(PackML, StateAndCommandCodesAreThePackTagsOnes) {
  // The codes a PLC programmer reads from the register table.
  EXPECT_EQ(static_cast<int>(Clearing), 1);
  EXPECT_EQ(static_cast<int>(Stopped), 2);
  EXPECT_EQ(static_cast<int>(Idle), 4);
  EXPECT_EQ(static_cast<int>(Execute), 6);
  EXPECT_EQ(static_cast<int>(Aborted), 9);
  EXPECT_EQ(static_cast<int>(Held), 11);
  EXPECT_EQ(static_cast<int>(Resetting), 15);
  EXPECT_EQ(static_cast<int>(Complete), 17);
  EXPECT_EQ(static_cast<int>(Command::Reset), 1);
  EXPECT_EQ(static_cast<int>(Command::Start), 2);
  EXPECT_EQ(static_cast<int>(Command::Stop), 3);
  EXPECT_EQ(static_cast<int>(Command::Hold), 4);
  EXPECT_EQ(static_cast<int>(Command::Unhold), 5);
  EXPECT_EQ(static_cast<int>(Command::Abort), 8);
  EXPECT_EQ(static_cast<int>(Command::Clear), 9);
  for (const State state : all_states()) {
    EXPECT_EQ(state_from_code(static_cast<std::uint16_t>(state)), state);
  }
  EXPECT_FALSE(state_from_code(18));
  EXPECT_FALSE(command_from_code(0));
  EXPECT_FALSE(command_from_code(11));
}

TEST(PackML, EveryStateAcceptsExactlyTheStandardsCommands) {
  const auto expected = standard_transitions();
  for (const State state : all_states()) {
    for (const Command command : all_commands()) {
      const auto found = expected.find({state, command});
      const auto got = target(state, command);
      if (found == expected.end()) {
        EXPECT_FALSE(got) << name(command) << " in " << name(state);
      } else {
        ASSERT_TRUE(got) << name(command) << " in " << name(state);
        EXPECT_EQ(*got, found->second) << name(command) << " in " << name(state);
      }
    }
  }
}

TEST(PackML, AcceptedListsWhatTargetAllows) {
  for (const State state : all_states()) {
    std::set<Command> listed(accepted(state).begin(), accepted(state).end());
    for (const Command command : all_commands()) {
      EXPECT_EQ(listed.count(command) == 1, target(state, command).has_value())
          << name(command) << " in " << name(state);
    }
  }
  EXPECT_TRUE(accepted(Aborting).empty());
}

TEST(PackML, ActingStatesEndInTheWaitingStateTheStandardNames) {
  const std::map<State, State> expected = {
      {Resetting, Idle},    {Starting, Execute},     {Completing, Complete},  {Holding, Held},
      {Unholding, Execute}, {Suspending, Suspended}, {Unsuspending, Execute}, {Stopping, Stopped},
      {Aborting, Aborted},  {Clearing, Stopped},
  };
  for (const State state : all_states()) {
    const auto found = expected.find(state);
    EXPECT_EQ(is_acting(state), found != expected.end()) << name(state);
    if (found != expected.end()) {
      EXPECT_EQ(when_complete(state), found->second) << name(state);
    }
  }
}

TEST(PackML, EveryStateIsReachableFromStoppedAndStoppedFromEveryState) {
  // Edges: commands and state completions (plus Execute's own end through Completing).
  const auto successors = [](State state) {
    std::vector<State> out;
    for (const Command command : all_commands()) {
      if (auto next = target(state, command)) out.push_back(*next);
    }
    if (auto next = when_complete(state)) out.push_back(*next);
    return out;
  };
  const auto reachable_from = [&](State start) {
    std::set<State> seen{start};
    std::queue<State> todo;
    todo.push(start);
    while (!todo.empty()) {
      for (const State next : successors(todo.front())) {
        if (seen.insert(next).second) todo.push(next);
      }
      todo.pop();
    }
    return seen;
  };
  const auto from_stopped = reachable_from(Stopped);
  for (const State state : all_states()) {
    if (state == Undefined) continue;
    EXPECT_TRUE(from_stopped.count(state)) << name(state) << " unreachable from Stopped";
    EXPECT_TRUE(reachable_from(state).count(Stopped))
        << "no way back to Stopped from " << name(state);
  }
}

TEST(PackML, AResetNeverStartsACycle) {
  Machine machine;
  ASSERT_EQ(machine.state(), Stopped);
  ASSERT_TRUE(machine.apply(Command::Reset));
  ASSERT_EQ(machine.state(), Resetting);
  ASSERT_TRUE(machine.complete_acting());
  EXPECT_EQ(machine.state(), Idle);
  // Only a Start leaves Idle for work.
  EXPECT_EQ(machine.complete_acting().error().code, ErrorCode::WrongState);
  EXPECT_EQ(machine.state(), Idle);
}

TEST(PackML, AWholeCycleWithAHoldWalksTheStandardPath) {
  Machine machine;
  const std::vector<State> expected = {Resetting, Idle,    Starting,   Execute,  Holding,   Held,
                                       Unholding, Execute, Completing, Complete, Resetting, Idle};
  std::vector<State> seen;
  const auto record = [&](Result<State> state) {
    ASSERT_TRUE(state) << state.error().message;
    seen.push_back(*state);
  };
  record(machine.apply(Command::Reset));
  record(machine.complete_acting());
  record(machine.apply(Command::Start));
  record(machine.complete_acting());
  record(machine.apply(Command::Hold));
  record(machine.complete_acting());
  record(machine.apply(Command::Unhold));
  record(machine.complete_acting());
  record(machine.execute_done());
  record(machine.complete_acting());
  record(machine.apply(Command::Reset));
  record(machine.complete_acting());
  EXPECT_EQ(seen, expected);
}

TEST(PackML, ARefusedCommandChangesNothingAndSaysWhatIsAccepted) {
  Machine machine(Held);
  const auto refused = machine.apply(Command::Start);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().code, ErrorCode::WrongState);
  EXPECT_EQ(refused.error().message,
            "Start is not accepted in Held (accepted: Stop, Unhold, Abort)");
  EXPECT_EQ(machine.state(), Held);
  EXPECT_EQ(refusal(Aborting, Command::Clear),
            "Clear is not accepted in Aborting (it accepts no command)");
}

TEST(PackML, AFaultAbortsFromAnyStateButLeavesAnAbortAsItIs) {
  for (const State state : all_states()) {
    if (state == Undefined) continue;
    Machine machine(state);
    const State after = machine.abort_on_fault();
    if (state == Aborting || state == Aborted) {
      EXPECT_EQ(after, state);
    } else {
      EXPECT_EQ(after, Aborting) << name(state);
    }
  }
  Machine aborted(Aborting);
  ASSERT_TRUE(aborted.complete_acting());
  EXPECT_EQ(aborted.state(), Aborted);
  // After an abort only Clear, then Reset, then Start lead back to work.
  EXPECT_FALSE(aborted.apply(Command::Reset));
  EXPECT_FALSE(aborted.apply(Command::Start));
  ASSERT_TRUE(aborted.apply(Command::Clear));
  ASSERT_TRUE(aborted.complete_acting());
  EXPECT_EQ(aborted.state(), Stopped);
}

TEST(PackML, NamesReadBack) {
  for (const Command command : all_commands()) {
    EXPECT_EQ(command_from_name(name(command)), command);
  }
  EXPECT_EQ(command_from_name("unhold"), Command::Unhold);
  EXPECT_EQ(command_from_name("START"), Command::Start);
  EXPECT_FALSE(command_from_name("go"));
  EXPECT_EQ(name(Execute), "Execute");
  EXPECT_EQ(name(Phase::TurningOver), "turning-over");
}

}  // namespace
}  // namespace hullform::daemon
