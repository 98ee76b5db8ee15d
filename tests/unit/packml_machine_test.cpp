#include <catch2/catch.hpp>

#include <map>
#include <queue>
#include <set>

#include "sequencer/packml_machine.hpp"

using namespace thermocell;
using namespace thermocell::sequencer;
using S = PackMlState;
using C = PackMlCommand;

namespace {

const S kStates[] = {S::Stopped,  S::Resetting, S::Idle,     S::Starting, S::Execute,  S::Completing, S::Complete,
                     S::Holding,  S::Held,      S::Unholding, S::Stopping, S::Aborting, S::Aborted,   S::Clearing};
const C kCommands[] = {C::Reset, C::Start, C::Stop, C::Hold, C::Unhold, C::Suspend, C::Unsuspend, C::Abort, C::Clear};

}  // namespace

TEST_CASE("PackML: a job's path from Stopped to Complete and back to Idle", "[packml]") {
  PackMlMachine m;
  CHECK(m.state() == S::Stopped);
  const auto step = [&](Transition t, S expected) {
    INFO(t.reason);
    CHECK(t.accepted);
    CHECK(m.state() == expected);
  };
  step(m.command(C::Reset), S::Resetting);
  step(m.state_complete(), S::Idle);
  step(m.command(C::Start), S::Starting);
  step(m.state_complete(), S::Execute);
  step(m.command(C::Hold), S::Holding);
  step(m.state_complete(), S::Held);
  step(m.command(C::Unhold), S::Unholding);
  step(m.state_complete(), S::Execute);
  step(m.state_complete(), S::Completing);
  step(m.state_complete(), S::Complete);
  step(m.command(C::Reset), S::Resetting);
  step(m.state_complete(), S::Idle);
}

TEST_CASE("PackML: Abort and faults reach Aborting from every state but the abort itself", "[packml]") {
  for (const S s : kStates) {
    INFO(to_string(s));
    PackMlMachine by_command(s), by_fault(s);
    const Transition a = by_command.command(C::Abort);
    const Transition f = by_fault.fault(Fault{FaultSource::Lamps, FaultStatus::DeviceFault, "over-temperature"});
    if (s == S::Aborting || s == S::Aborted) {
      CHECK_FALSE(a.accepted);
      CHECK_FALSE(f.accepted);
      CHECK(by_fault.state() == s);
      REQUIRE(f.fault);
      CHECK(f.fault->source == FaultSource::Lamps);
    } else {
      CHECK(a.accepted);
      CHECK(by_command.state() == S::Aborting);
      CHECK(by_fault.state() == S::Aborting);
      REQUIRE(f.fault);
      CHECK(f.fault->status == FaultStatus::DeviceFault);
      CHECK(f.reason == "lamps: device fault: over-temperature");
    }
  }
  // Aborted is left only by Clear, and Clearing ends in Stopped.
  PackMlMachine m(S::Aborted);
  for (const C c : kCommands) {
    if (c != C::Clear) CHECK_FALSE(m.command(c).accepted);
  }
  CHECK(m.command(C::Clear).accepted);
  CHECK(m.state_complete().to == S::Stopped);
}

TEST_CASE("PackML: Stop ends every running or waiting state in Stopped", "[packml]") {
  const std::set<S> stoppable = {S::Resetting, S::Idle,    S::Starting, S::Execute,  S::Completing,
                                 S::Complete,  S::Holding, S::Held,     S::Unholding};
  for (const S s : kStates) {
    INFO(to_string(s));
    PackMlMachine m(s);
    const Transition t = m.command(C::Stop);
    CHECK(t.accepted == (stoppable.count(s) == 1));
    if (t.accepted) {
      CHECK(m.state() == S::Stopping);
      CHECK(m.state_complete().to == S::Stopped);
    }
  }
}

TEST_CASE("PackML: refused commands leave the state and say what to do", "[packml]") {
  PackMlMachine m;
  Transition t = m.command(C::Start);
  CHECK_FALSE(t.accepted);
  CHECK(m.state() == S::Stopped);
  CHECK(t.reason == "Start is not allowed in Stopped: Reset first");
  t = PackMlMachine(S::Aborted).command(C::Reset);
  CHECK(t.reason == "Reset is not allowed in Aborted: Clear first");
  t = PackMlMachine(S::Execute).command(C::Suspend);
  CHECK(t.reason == "Suspend is not allowed in Execute: thermocell does not use the Suspended states");
  t = PackMlMachine(S::Held).state_complete();
  CHECK_FALSE(t.accepted);
  CHECK(t.reason == "Held is not an acting state; it ends only by a command");
  // Waiting states do not end by themselves, acting ones always lead on.
  for (const S s : kStates) {
    INFO(to_string(s));
    CHECK(is_acting(s) == completion_state(s).has_value());
  }
}

TEST_CASE("PackML: from every state Stopped is reachable, and every state is reachable from Stopped", "[packml]") {
  // Over commands and completions: no dead end, no unreachable state.
  const auto successors = [](S s) {
    std::set<S> next;
    for (const C c : kCommands) {
      if (const auto to = next_state(s, c)) next.insert(*to);
    }
    if (const auto to = completion_state(s)) next.insert(*to);
    return next;
  };
  const auto reachable = [&](S from) {
    std::set<S> seen{from};
    std::queue<S> frontier;
    frontier.push(from);
    while (!frontier.empty()) {
      for (const S n : successors(frontier.front())) {
        if (seen.insert(n).second) frontier.push(n);
      }
      frontier.pop();
    }
    return seen;
  };
  const std::set<S> from_stopped = reachable(S::Stopped);
  for (const S s : kStates) {
    INFO(to_string(s));
    CHECK(from_stopped.count(s) == 1);
    CHECK(reachable(s).count(S::Stopped) == 1);
  }
}
