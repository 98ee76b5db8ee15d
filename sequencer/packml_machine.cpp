#include "sequencer/packml_machine.hpp"

namespace thermocell::sequencer {

using S = PackMlState;
using C = PackMlCommand;

bool is_acting(PackMlState s) {
  switch (s) {
    case S::Resetting:
    case S::Starting:
    case S::Execute:
    case S::Completing:
    case S::Holding:
    case S::Unholding:
    case S::Stopping:
    case S::Aborting:
    case S::Clearing: return true;
    default: return false;
  }
}

std::optional<PackMlState> completion_state(PackMlState s) {
  switch (s) {
    case S::Resetting: return S::Idle;
    case S::Starting: return S::Execute;
    case S::Execute: return S::Completing;
    case S::Completing: return S::Complete;
    case S::Holding: return S::Held;
    case S::Unholding: return S::Execute;
    case S::Stopping: return S::Stopped;
    case S::Aborting: return S::Aborted;
    case S::Clearing: return S::Stopped;
    default: return std::nullopt;
  }
}

std::optional<PackMlState> next_state(PackMlState s, PackMlCommand c) {
  if (c == C::Abort) {
    if (s == S::Aborting || s == S::Aborted || s == S::Undefined) return std::nullopt;
    return S::Aborting;
  }
  if (c == C::Stop) {
    switch (s) {
      case S::Resetting:
      case S::Idle:
      case S::Starting:
      case S::Execute:
      case S::Completing:
      case S::Complete:
      case S::Holding:
      case S::Held:
      case S::Unholding: return S::Stopping;
      default: return std::nullopt;
    }
  }
  switch (c) {
    case C::Reset:
      if (s == S::Stopped || s == S::Complete) return S::Resetting;
      return std::nullopt;
    case C::Start:
      if (s == S::Idle) return S::Starting;
      return std::nullopt;
    case C::Hold:
      if (s == S::Execute || s == S::Unholding) return S::Holding;
      return std::nullopt;
    case C::Unhold:
      if (s == S::Held) return S::Unholding;
      return std::nullopt;
    case C::Clear:
      if (s == S::Aborted) return S::Clearing;
      return std::nullopt;
    default: return std::nullopt;  // None, Suspend, Unsuspend: not used by thermocell
  }
}

namespace {

// What an operator should do instead, in the words of the PackML model.
std::string hint(PackMlState s, PackMlCommand c) {
  if (c == C::Suspend || c == C::Unsuspend) return "thermocell does not use the Suspended states";
  if (c == C::None) return "no command";
  switch (s) {
    case S::Stopped: return "Reset first";
    case S::Aborted: return "Clear first";
    case S::Complete: return "Reset for the next job";
    case S::Idle: return "Start, Stop or Abort";
    case S::Held: return "Unhold, Stop or Abort";
    case S::Aborting: return "the abort is running";
    case S::Stopping: return "the stop is running; only Abort";
    case S::Clearing: return "clearing; only Abort";
    default: return "wait until " + std::string(to_string(s)) + " has finished, or Stop or Abort";
  }
}

}  // namespace

Transition PackMlMachine::go(PackMlState to, std::string reason) {
  Transition t{true, state_, to, std::move(reason), std::nullopt};
  state_ = to;
  return t;
}

Transition PackMlMachine::refuse(std::string reason) const { return {false, state_, state_, std::move(reason), std::nullopt}; }

Transition PackMlMachine::command(PackMlCommand c) {
  if (const auto to = next_state(state_, c)) return go(*to, "");
  return refuse(std::string(to_string(c)) + " is not allowed in " + std::string(to_string(state_)) + ": " + hint(state_, c));
}

Transition PackMlMachine::state_complete() {
  if (const auto to = completion_state(state_)) return go(*to, "");
  return refuse(std::string(to_string(state_)) + " is not an acting state; it ends only by a command");
}

Transition PackMlMachine::fault(const Fault& fault) {
  Transition t = state_ == S::Aborting || state_ == S::Aborted
                     ? refuse("already " + std::string(to_string(state_)) + ": " + fault.to_string())
                     : go(S::Aborting, fault.to_string());
  t.fault = fault;
  return t;
}

}  // namespace thermocell::sequencer
