#pragma once

#include <nlohmann/json.hpp>

#include <cstdint>
#include <optional>
#include <filesystem>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "core/clock.hpp"
#include "core/durable_file.hpp"
#include "core/fault.hpp"
#include "sequencer/job_event.hpp"

// Job storage as ARCHITECTURE.md "Job directory" lays it out:
//   jobs/<job-id>/plan.yaml       the plan as run (copied)
//   jobs/<job-id>/journal.jsonl   one JSON record per line, fsynced: the truth for resume
//   jobs/<job-id>/fields/<n>/     a field's results
// A crash at any instant (kill -9, power) leaves a job that resume continues: files
// are written under a temporary name, fsynced and renamed (and the folder fsynced),
// and a journal line that was being written when the process died is dropped on
// reading; a field counts as done only once its "field_complete" record is in.
namespace thermocell::controller {

using thermocell::StorageError;
using thermocell::sync_path;
using thermocell::write_atomically;

class Journal {
 public:
  // Opens or creates the journal and reads what it holds. A last line without its
  // newline, or one that is no JSON, was cut by a crash: it is dropped and cut off
  // the file, so new records start on a clean line. A bad line before the last is
  // damage, not a crash: StorageError names the file and line.
  // `read_only`: only read (listing jobs); nothing is cut or appended.
  explicit Journal(std::filesystem::path file, bool read_only = false);
  static constexpr std::uintmax_t kMaxBytes = 64 * 1024 * 1024;
  ~Journal();
  Journal(Journal&& other) noexcept;
  Journal& operator=(Journal&&) = delete;
  Journal(const Journal&) = delete;
  Journal& operator=(const Journal&) = delete;

  // One record a line; returns once the line is on disk (fdatasync).
  void append(const nlohmann::json& record);
  const std::vector<nlohmann::json>& records() const { return records_; }
  bool dropped_torn_line() const { return dropped_torn_line_; }
  const std::filesystem::path& file() const { return file_; }

 private:
  std::filesystem::path file_;
  int fd_ = -1;
  std::vector<nlohmann::json> records_;
  bool dropped_torn_line_ = false;
};

// A fault in a journal record: {"source": "camera", "status": "measurement void",
// "detail": ...}, the names core/fault.hpp gives; back, nothing when the record's
// fault is missing or not of that form.
nlohmann::json fault_json(const Fault& fault);
std::optional<Fault> fault_from_json(const nlohmann::json& value);
// A journal record of a sequencer event: {"event": kind, "field": id, "fault":
// fault_json, "detail": ...}, the field and the fault only where the event has them.
nlohmann::json event_record(const sequencer::JobEvent& event);

// One inspection job's folder and journal.
class Job {
 public:
  Job(std::filesystem::path dir, std::string id, bool read_only = false);

  const std::string& id() const { return id_; }
  const std::filesystem::path& dir() const { return dir_; }
  Journal& journal() { return journal_; }
  const std::vector<nlohmann::json>& records() const { return journal_.records(); }

  // Appends {"event": event, "t": seconds on the daemon clock, ...fields}.
  void record(std::string_view event, Clock::time_point t, nlohmann::json fields = nlohmann::json::object());
  // The field's folder, created and synced.
  std::filesystem::path field_dir(int field_id) const;
  // After every file of the field is written: the journal says it is done.
  void field_complete(int field_id, Clock::time_point t, nlohmann::json summary = nlohmann::json::object());

  // From the journal, the truth for resume.
  std::set<int> completed_fields() const;
  // The last record's event ("created", "field_complete", "aborted", "complete", ...).
  std::string last_event() const;
  // The plan file the job was created from (its "created" record); plan.yaml is
  // its verbatim copy, whose relative paths are named from this file's folder.
  std::filesystem::path plan_source() const;
  // The folder plan.yaml's relative paths are named from (load_plan's relative_to);
  // empty when the journal names no source.
  std::filesystem::path plan_folder() const;
  bool finished() const { return last_event() == "complete"; }

 private:
  std::filesystem::path dir_;
  std::string id_;
  Journal journal_;
};

struct JobSummary {
  std::string id;
  std::string plan_name;
  std::string last_event;
  std::size_t fields_total = 0;
  std::size_t fields_complete = 0;
  bool resumable = false;  // started, not complete
  std::string damaged;     // why the journal cannot be read; empty when it can
};

class JobStore {
 public:
  explicit JobStore(std::filesystem::path root);
  const std::filesystem::path& root() const { return root_; }

  // A new job: an id from the time and the plan's name, plan.yaml copied, and a
  // first journal record naming the plan and its field ids.
  Job create(const std::filesystem::path& plan_file, std::string_view plan_name, const std::vector<int>& field_ids,
             Clock::time_point t, std::int64_t wall_clock_s);
  // An existing job, for resume or inspection; StorageError when it is not there.
  Job open(const std::string& id) const;
  std::vector<JobSummary> list() const;

 private:
  std::filesystem::path root_;
};

}  // namespace thermocell::controller
