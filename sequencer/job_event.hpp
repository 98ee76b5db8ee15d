#pragma once

#include <optional>
#include <string>
#include <string_view>

#include "core/fault.hpp"

// What the sequencer journals of a job (ARCHITECTURE.md "Job directory",
// journal.jsonl): a kind, the field where there is one, and the typed fault where
// one caused it. Readers (the report, resume, the tests) branch on these fields;
// `detail` is for people.
namespace thermocell::sequencer {

enum class JobEventKind {
  Started,       // a new job's first field is next
  Resumed,       // a job with fields already complete goes on
  Order,         // the order the fields are measured in
  FieldStarted,  // the field's move begins
  FieldVoid,     // the field's measurement does not count; it is measured again
  Storage,       // the job holds: the job directory cannot take the next field
  Aborting,      // the cell is being made safe
  Aborted,       // the cell is safe
  Complete,      // the model and the report are written
};
std::string_view to_string(JobEventKind kind);  // "field_void", ...
std::optional<JobEventKind> job_event_kind_from_string(std::string_view name);

struct JobEvent {
  JobEventKind kind = JobEventKind::Started;
  std::optional<int> field;
  std::optional<Fault> fault;
  std::string detail;
};

}  // namespace thermocell::sequencer
