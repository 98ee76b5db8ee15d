#pragma once

#include <cstdint>
#include <string_view>

namespace thermocell {

// PackML states with the numbers of the PackTags "StateCurrent" tag
// (ISA-TR88.00.02-2015, table 6), so a PLC programmer reads the same value in the
// PLC register map as in any PackML machine. Suspended states are not used by
// thermocell but keep their numbers.
enum class PackMlState : std::uint16_t {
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

constexpr std::string_view to_string(PackMlState state) {
  switch (state) {
    case PackMlState::Undefined: return "Undefined";
    case PackMlState::Clearing: return "Clearing";
    case PackMlState::Stopped: return "Stopped";
    case PackMlState::Starting: return "Starting";
    case PackMlState::Idle: return "Idle";
    case PackMlState::Suspended: return "Suspended";
    case PackMlState::Execute: return "Execute";
    case PackMlState::Stopping: return "Stopping";
    case PackMlState::Aborting: return "Aborting";
    case PackMlState::Aborted: return "Aborted";
    case PackMlState::Holding: return "Holding";
    case PackMlState::Held: return "Held";
    case PackMlState::Unholding: return "Unholding";
    case PackMlState::Suspending: return "Suspending";
    case PackMlState::Unsuspending: return "Unsuspending";
    case PackMlState::Resetting: return "Resetting";
    case PackMlState::Completing: return "Completing";
    case PackMlState::Complete: return "Complete";
  }
  return "unknown";
}

// PackML commands (ISA-TR88 "CntrlCmd"), the numbers the PLC writes, and one of
// thermocell's own beyond PackML's range.
enum class PackMlCommand : std::uint16_t {
  None = 0,
  Reset = 1,
  Start = 2,
  Stop = 3,
  Hold = 4,
  Unhold = 5,
  Suspend = 6,
  Unsuspend = 7,
  Abort = 8,
  Clear = 9,
  // Start that continues the newest resumable job of the selected plan instead of
  // a new job, on the operator's or the PLC's command.
  Resume = 64,
};

constexpr std::string_view to_string(PackMlCommand command) {
  switch (command) {
    case PackMlCommand::None: return "None";
    case PackMlCommand::Reset: return "Reset";
    case PackMlCommand::Start: return "Start";
    case PackMlCommand::Stop: return "Stop";
    case PackMlCommand::Hold: return "Hold";
    case PackMlCommand::Unhold: return "Unhold";
    case PackMlCommand::Suspend: return "Suspend";
    case PackMlCommand::Unsuspend: return "Unsuspend";
    case PackMlCommand::Abort: return "Abort";
    case PackMlCommand::Clear: return "Clear";
    case PackMlCommand::Resume: return "Resume";
  }
  return "unknown";
}

}  // namespace thermocell
