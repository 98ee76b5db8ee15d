#pragma once

#include <optional>
#include <string>

#include "core/fault.hpp"
#include "protocols/packml.hpp"

// The top level of thermocell's state machine: PackML (ISA-TR88.00.02) without
// the Suspended branch, as a transition table driven one event at a time. An
// event is an operator or PLC command, the end of an acting state's work
// ("state complete", SC), or a fault. Pure: what each state does lives in the
// sequencer; this only says where an event leads, or why it is refused.
//
//   Stopped --Reset--> Resetting --SC--> Idle --Start--> Starting --SC--> Execute
//   Execute --SC--> Completing --SC--> Complete --Reset--> Resetting
//   Execute --Hold--> Holding --SC--> Held --Unhold--> Unholding --SC--> Execute
//   (any but Stopped, Stopping, Aborting, Aborted, Clearing) --Stop--> Stopping --SC--> Stopped
//   (any but Aborting, Aborted) --Abort or fault--> Aborting --SC--> Aborted --Clear--> Clearing --SC--> Stopped
namespace thermocell::sequencer {

struct Transition {
  bool accepted = false;
  PackMlState from = PackMlState::Undefined;
  PackMlState to = PackMlState::Undefined;  // == from when refused
  std::string reason;                       // why refused, or the fault that aborted, for people
  std::optional<Fault> fault;               // the fault that aborted, or would have
};

// Acting states end by their own work (SC); waiting states only by a command.
bool is_acting(PackMlState state);

// Where `command` leads from `state`, or nothing when PackML does not allow it.
std::optional<PackMlState> next_state(PackMlState state, PackMlCommand command);
// Where the end of `state`'s work leads (acting states only).
std::optional<PackMlState> completion_state(PackMlState state);

class PackMlMachine {
 public:
  explicit PackMlMachine(PackMlState initial = PackMlState::Stopped) : state_(initial) {}
  PackMlState state() const { return state_; }

  Transition command(PackMlCommand command);
  Transition state_complete();
  // A device or deadline fault: Aborting from any state but Aborting and Aborted
  // (there it is recorded, the abort already runs).
  Transition fault(const Fault& fault);

 private:
  Transition go(PackMlState to, std::string reason);
  Transition refuse(std::string reason) const;
  PackMlState state_;
};

}  // namespace thermocell::sequencer
