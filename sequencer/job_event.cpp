#include "sequencer/job_event.hpp"

#include "core/enum_names.hpp"

namespace thermocell::sequencer {

std::string_view to_string(JobEventKind kind) {
  switch (kind) {
    case JobEventKind::Started: return "started";
    case JobEventKind::Resumed: return "resumed";
    case JobEventKind::Order: return "order";
    case JobEventKind::FieldStarted: return "field_started";
    case JobEventKind::FieldVoid: return "field_void";
    case JobEventKind::Storage: return "storage";
    case JobEventKind::Aborting: return "aborting";
    case JobEventKind::Aborted: return "aborted";
    case JobEventKind::Complete: return "complete";
  }
  return "unknown";
}

std::optional<JobEventKind> job_event_kind_from_string(std::string_view name) {
  return enum_from_string(name, JobEventKind::Complete);
}

}  // namespace thermocell::sequencer
