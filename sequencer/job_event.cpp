#include "sequencer/job_event.hpp"

#include "core/enum_names.hpp"

namespace thermocell::sequencer {

constexpr std::string_view kJobEventKindNames[] = {"started", "resumed",  "order",   "field_started", "field_void",
                                                   "storage", "aborting", "aborted", "complete"};

std::string_view to_string(JobEventKind kind) {
  return name_at(kJobEventKindNames, kind);
}

std::optional<JobEventKind> job_event_kind_from_string(std::string_view name) {
  return enum_from_string(name, JobEventKind::Complete);
}

}  // namespace thermocell::sequencer
