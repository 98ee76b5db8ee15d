#include "drivers/plc_link.hpp"

namespace thermocell::drivers {

std::string_view to_string(CommandResult result) {
  switch (result) {
    case CommandResult::None: return "none";
    case CommandResult::Accepted: return "accepted";
    case CommandResult::InvalidInState: return "invalid in this state";
    case CommandResult::BlockedByInterlock: return "blocked by interlock";
    case CommandResult::Unknown: return "unknown command";
  }
  return "unknown";
}

std::string_view to_string(JobResult result) {
  switch (result) {
    case JobResult::None: return "none";
    case JobResult::Pass: return "pass";
    case JobResult::DefectsFound: return "defects found";
    case JobResult::Aborted: return "aborted";
  }
  return "unknown";
}

}  // namespace thermocell::drivers
