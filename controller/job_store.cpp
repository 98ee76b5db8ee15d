#include "controller/job_store.hpp"

#include <optional>

#include "core/durable_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <fstream>
#include <sstream>
#include <utility>

namespace thermocell::controller {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string job_id(std::int64_t wall_clock_s, std::string_view plan_name) {
  const std::time_t t = static_cast<std::time_t>(wall_clock_s);
  std::tm utc{};
  gmtime_r(&t, &utc);
  char stamp[32];
  std::strftime(stamp, sizeof(stamp), "%Y%m%dT%H%M%SZ", &utc);
  std::string name;
  for (const char c : plan_name) name += (std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '-') ? c : '_';
  return std::string(stamp) + "-" + name;
}

}  // namespace

// ---- journal ----

Journal::Journal(fs::path file, bool read_only) : file_(std::move(file)) {
  errno = 0;
  std::string text;
  {
    // A job writes a few records per field; a journal this large is not one.
    std::error_code size_error;
    const std::uintmax_t size = fs::file_size(file_, size_error);
    if (!size_error && size > kMaxBytes) {
      throw StorageError(file_.string() + ": " + std::to_string(size) + " bytes, more than a journal holds (" +
                         std::to_string(kMaxBytes) + "); not a thermocell journal");
    }
    std::ifstream in(file_, std::ios::binary);
    std::ostringstream all;
    all << in.rdbuf();
    text = all.str();
  }
  std::size_t start = 0, line = 0, keep = 0;
  while (start < text.size()) {
    ++line;
    const std::size_t end = text.find('\n', start);
    const bool last = end == std::string::npos || text.find_first_not_of(" \t\r\n", end + 1) == std::string::npos;
    const std::string_view content(text.data() + start, (end == std::string::npos ? text.size() : end) - start);
    json record = json::parse(content, nullptr, false);
    // Every record is an object naming its event; anything else is damage too.
    const bool well_formed = !record.is_discarded() && record.is_object() && record.contains("event") && record["event"].is_string();
    if (end == std::string::npos || !well_formed) {
      if (!last) {
        throw StorageError(file_.string() + ":" + std::to_string(line) + ": a damaged journal record before the last one");
      }
      dropped_torn_line_ = true;  // cut by a crash while it was being written
      break;
    }
    records_.push_back(std::move(record));
    start = end + 1;
    keep = start;
  }
  if (read_only) return;
  fd_ = ::open(file_.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd_ < 0) fail_file(file_, "cannot open the journal");
  if (dropped_torn_line_ && ::ftruncate(fd_, static_cast<off_t>(keep)) != 0) fail_file(file_, "cannot cut the torn record");
  if (::fsync(fd_) != 0) fail_file(file_, "fsync failed");
}

Journal::~Journal() {
  if (fd_ >= 0) ::close(fd_);
}

Journal::Journal(Journal&& other) noexcept
    : file_(std::move(other.file_)),
      fd_(std::exchange(other.fd_, -1)),
      records_(std::move(other.records_)),
      dropped_torn_line_(other.dropped_torn_line_) {}

void Journal::append(const json& record) {
  errno = 0;
  if (fd_ < 0) fail_file(file_, "the journal is open read-only");
  const std::string line = record.dump() + "\n";
  // A write that fails half-way (a full disk) is cut back, so that the journal ends
  // on its last whole record and the next append starts a clean line.
  struct stat before {};
  if (::fstat(fd_, &before) != 0) fail_file(file_, "fstat failed");
  try {
    write_all(fd_, line, file_);
    if (::fdatasync(fd_) != 0) fail_file(file_, "fdatasync failed");
  } catch (const StorageError&) {
    const int saved = errno;
    if (::ftruncate(fd_, before.st_size) == 0) ::fdatasync(fd_);
    errno = saved;
    throw;
  }
  records_.push_back(record);
}

// ---- job ----

Job::Job(fs::path dir, std::string id, bool read_only)
    : dir_(std::move(dir)), id_(std::move(id)), journal_(dir_ / "journal.jsonl", read_only) {}

void Job::record(std::string_view event, Clock::time_point t, json fields) {
  json r = std::move(fields);
  r["event"] = event;
  r["t"] = to_seconds(t);
  journal_.append(r);
}

fs::path Job::field_dir(int field_id) const {
  const fs::path dir = dir_ / "fields" / std::to_string(field_id);
  if (!fs::exists(dir)) {
    fs::create_directories(dir);
    sync_path(dir.parent_path());
  }
  return dir;
}

void Job::field_complete(int field_id, Clock::time_point t, json summary) {
  const fs::path dir = dir_ / "fields" / std::to_string(field_id);
  if (fs::exists(dir)) {
    for (const auto& entry : fs::directory_iterator(dir)) {
      if (entry.is_regular_file()) sync_path(entry.path());
    }
    sync_path(dir);
  }
  summary["field"] = field_id;
  record("field_complete", t, std::move(summary));
}

std::set<int> Job::completed_fields() const {
  std::set<int> done;
  for (const json& r : journal_.records()) {
    if (r.value("event", "") == "field_complete" && r.contains("field")) done.insert(r["field"].get<int>());
  }
  return done;
}

fs::path Job::plan_source() const {
  for (const auto& r : journal_.records()) {
    if (r.value("event", "") == "created" && r.contains("plan_file") && r["plan_file"].is_string()) {
      return r["plan_file"].get<std::string>();
    }
  }
  return {};
}

fs::path Job::plan_folder() const {
  const fs::path source = plan_source();
  return source.empty() ? fs::path() : source.parent_path();
}

std::string Job::last_event() const {
  return journal_.records().empty() ? "" : journal_.records().back().value("event", "");
}

json fault_json(const Fault& fault) {
  return {{"source", std::string(to_string(fault.source))}, {"status", std::string(to_string(fault.status))}, {"detail", fault.detail}};
}

std::optional<Fault> fault_from_json(const json& value) {
  if (!value.is_object()) return std::nullopt;
  const auto source = fault_source_from_string(value.value("source", ""));
  const auto status = fault_status_from_string(value.value("status", ""));
  if (!source || !status) return std::nullopt;
  return Fault{*source, *status, value.value("detail", "")};
}

json event_record(const sequencer::JobEvent& event) {
  json record = json::object();
  if (event.field) record["field"] = *event.field;
  if (event.fault) record["fault"] = fault_json(*event.fault);
  record["detail"] = event.detail;
  return record;
}

// ---- store ----

JobStore::JobStore(fs::path root) : root_(std::move(root)) { fs::create_directories(root_); }

Job JobStore::create(const fs::path& plan_file, std::string_view plan_name, const std::vector<int>& field_ids,
                     Clock::time_point t, std::int64_t wall_clock_s) {
  std::string id = job_id(wall_clock_s, plan_name);
  for (int n = 2; fs::exists(root_ / id); ++n) id = job_id(wall_clock_s, plan_name) + "-" + std::to_string(n);
  const fs::path dir = root_ / id;
  fs::create_directories(dir / "fields");
  std::ifstream in(plan_file, std::ios::binary);
  if (!in) throw StorageError(plan_file.string() + ": cannot read the plan to copy it into the job");
  std::ostringstream plan;
  plan << in.rdbuf();
  write_atomically(dir / "plan.yaml", plan.str());
  sync_path(root_);
  Job job(dir, id);
  job.record("created", t, {{"plan", std::string(plan_name)}, {"plan_file", plan_file.string()}, {"fields", field_ids}});
  return job;
}

Job JobStore::open(const std::string& id) const {
  const fs::path dir = root_ / id;
  if (id.empty() || id.find('/') != std::string::npos || !fs::exists(dir / "journal.jsonl")) {
    throw StorageError(dir.string() + ": no such job (no journal.jsonl)");
  }
  return Job(dir, id);
}

std::vector<JobSummary> JobStore::list() const {
  std::vector<JobSummary> jobs;
  for (const auto& entry : fs::directory_iterator(root_)) {
    if (!entry.is_directory() || !fs::exists(entry.path() / "journal.jsonl")) continue;
    JobSummary s;
    s.id = entry.path().filename().string();
    // One damaged job is listed as such; it never hides the others.
    std::optional<Job> opened;
    try {
      opened.emplace(entry.path(), s.id, true);
    } catch (const std::exception& e) {
      s.damaged = e.what();
      jobs.push_back(s);
      continue;
    }
    const Job& job = *opened;
    s.last_event = job.last_event();
    const auto& records = job.records();
    if (!records.empty()) {
      s.plan_name = records.front().value("plan", "");
      if (records.front().contains("fields")) s.fields_total = records.front()["fields"].size();
    }
    s.fields_complete = job.completed_fields().size();
    s.resumable = !records.empty() && s.last_event != "complete";
    jobs.push_back(s);
  }
  std::sort(jobs.begin(), jobs.end(), [](const JobSummary& a, const JobSummary& b) { return a.id < b.id; });
  return jobs;
}

}  // namespace thermocell::controller
