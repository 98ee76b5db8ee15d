#include "controller/job_store.hpp"

#include <catch2/catch.hpp>

#include <fstream>
#include <signal.h>
#include <sstream>
#include <sys/wait.h>
#include <unistd.h>

#include "config/plan.hpp"
#include "controller/report.hpp"
#include "controller/report_html.hpp"
#include "core/durable_file.hpp"
#include "tests/support/failing_writes.hpp"
#include "tests/support/small_filesystem.hpp"
#include "tests/support/temp_dir.hpp"

using namespace thermocell;
using namespace thermocell::controller;
namespace fs = std::filesystem;

namespace {

std::string read_file(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

const fs::path kPlan = test::source_dir() / "config/plans/demo.yaml";

}  // namespace

TEST_CASE("Job store: a job's folder, plan copy and journal, completed fields survive a reopen", "[jobs]") {
  test::TempDir dir;
  JobStore store(dir.path() / "jobs");
  const ManualClock clock;
  Job job = store.create(kPlan, "demo panel", {1, 2, 3, 4}, clock.now(), 1797163200);
  CHECK(job.id() == "20261213T120000Z-demo_panel");
  CHECK(read_file(job.dir() / "plan.yaml") == read_file(kPlan));
  CHECK(job.plan_source() == kPlan);  // the copy's relative paths are named from there
  REQUIRE(job.records().size() == 1);
  CHECK(job.records()[0]["event"] == "created");
  CHECK(job.records()[0]["fields"].size() == 4);

  for (int field : {1, 2, 3}) {
    std::ofstream(job.field_dir(field) / "spots.json") << "{}";
    job.field_complete(field, clock.now(), {{"pose_method", "pnp"}});
  }
  const Job again = store.open(job.id());
  CHECK(again.completed_fields() == std::set<int>{1, 2, 3});
  CHECK(again.last_event() == "field_complete");
  CHECK_FALSE(again.finished());
  const auto jobs = store.list();
  REQUIRE(jobs.size() == 1);
  CHECK(jobs[0].plan_name == "demo panel");
  CHECK(jobs[0].fields_total == 4);
  CHECK(jobs[0].fields_complete == 3);
  CHECK(jobs[0].resumable);
  // The same second and plan: a second job gets its own folder.
  const Job second = store.create(kPlan, "demo panel", {1}, clock.now(), 1797163200);
  CHECK(second.id() == "20261213T120000Z-demo_panel-2");
  CHECK_THROWS_AS(store.open("no-such-job"), StorageError);
}

// The sequencer's events are data in the journal (sequencer/job_event.hpp): the
// report reads which field was measured again, and why, from the record's field and
// typed fault, never out of its text.
TEST_CASE("Job store: sequencer events are journaled with their field and typed fault, and the report reads them", "[jobs]") {
  using sequencer::JobEvent;
  using sequencer::JobEventKind;
  test::TempDir dir;
  JobStore store(dir.path() / "jobs");
  const ManualClock clock;
  Job job = store.create(kPlan, "demo panel", {1, 2}, clock.now(), 1797163200);
  const Fault lost{FaultSource::Camera, FaultStatus::MeasurementVoid, "4 frames lost: 1 field: 2"};
  for (const JobEvent& e : {JobEvent{JobEventKind::Started, {}, {}, "2 fields to measure"},
                            JobEvent{JobEventKind::FieldStarted, 2, {}, "field 2"},
                            JobEvent{JobEventKind::FieldVoid, 2, lost, "the detail is for people only"},
                            JobEvent{JobEventKind::FieldStarted, 1, {}, "field 1"}}) {
    job.record(to_string(e.kind), clock.now(), event_record(e));
  }
  const Job again = store.open(job.id());
  const nlohmann::json& voided = again.records()[3];
  CHECK(voided["event"] == "field_void");
  CHECK(voided["field"] == 2);
  const std::optional<Fault> fault = fault_from_json(voided["fault"]);
  REQUIRE(fault);
  CHECK(fault->source == FaultSource::Camera);
  CHECK(fault->status == FaultStatus::MeasurementVoid);
  CHECK(fault->detail == lost.detail);
  CHECK(again.records()[4]["field"] == 1);
  CHECK_FALSE(again.records()[1].contains("field"));
  CHECK_FALSE(fault_from_json({{"source", "toaster"}, {"status", "ok"}}));
  CHECK_FALSE(fault_from_json({{"source", "camera"}, {"status", "burnt"}}));

  const config::PlanConfig plan = config::default_plan_settings();
  const ReconstructionSummary nothing;
  ReportInputs inputs;
  inputs.plan = &plan;
  inputs.reconstruction = &nothing;
  inputs.journal = again.records();
  const nlohmann::json report = build_report(inputs);
  REQUIRE(report["remeasured"].size() == 1);
  CHECK(report["remeasured"][0]["field"] == 2);
  CHECK(report["remeasured"][0]["reason"] == lost.to_string());
}

TEST_CASE("Job store: a journal line cut by a crash is dropped, damage elsewhere is an error naming the line", "[jobs]") {
  test::TempDir dir;
  const fs::path file = dir.path() / "journal.jsonl";
  {
    Journal j(file);
    j.append({{"event", "created"}});
    j.append({{"event", "field_complete"}, {"field", 1}});
  }
  {
    std::ofstream(file, std::ios::app) << R"({"event":"field_complete","fi)";  // the process died here
  }
  {
    Journal j(file);
    CHECK(j.dropped_torn_line());
    REQUIRE(j.records().size() == 2);
    j.append({{"event", "resumed"}});
  }
  const Journal clean(file);
  CHECK_FALSE(clean.dropped_torn_line());
  REQUIRE(clean.records().size() == 3);
  CHECK(clean.records()[2]["event"] == "resumed");

  std::ofstream(file) << "{\"event\":\"created\"}\nnot json\n{\"event\":\"field_complete\"}\n";
  try {
    const Journal damaged(file);
    FAIL("a damaged journal was read");
  } catch (const StorageError& e) {
    CHECK_THAT(std::string(e.what()), Catch::StartsWith(file.string() + ":2: "));
  }
}

TEST_CASE("Job store: a damaged job is listed as damaged, with the reason, beside the others", "[jobs]") {
  test::TempDir dir;
  JobStore store(dir.path() / "jobs");
  const ManualClock clock;
  const Job first = store.create(kPlan, "first", {1}, clock.now(), 1797163200);
  const Job broken = store.create(kPlan, "broken", {1}, clock.now(), 1797163201);
  const Job last = store.create(kPlan, "last", {1}, clock.now(), 1797163202);
  std::ofstream(broken.dir() / "journal.jsonl") << "not json\n{\"event\":\"created\"}\n";
  const auto jobs = store.list();
  REQUIRE(jobs.size() == 3);
  CHECK(jobs[0].id == first.id());
  CHECK(jobs[0].damaged.empty());
  CHECK(jobs[1].id == broken.id());
  CHECK_THAT(jobs[1].damaged, Catch::Contains("journal.jsonl:1: a damaged journal record"));
  CHECK_FALSE(jobs[1].resumable);
  CHECK(jobs[2].id == last.id());
  CHECK(jobs[2].resumable);
}

TEST_CASE("Job store: files are replaced whole, never left half written", "[jobs]") {
  test::TempDir dir;
  const fs::path file = dir.path() / "report.json";
  write_atomically(file, "first");
  write_atomically(file, "second, longer");
  CHECK(read_file(file) == "second, longer");
  CHECK_FALSE(fs::exists(file.string() + ".tmp"));
  CHECK_THROWS_AS(write_atomically(dir.path() / "no-such-folder" / "x.json", "x"), StorageError);
}

TEST_CASE("Job store: kill -9 while appending keeps every acknowledged record", "[jobs]") {
  test::TempDir dir;
  const fs::path file = dir.path() / "journal.jsonl";
  int acks[2];
  REQUIRE(pipe(acks) == 0);
  const pid_t child = fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    ::close(acks[0]);
    Journal j(file);
    for (int i = 0;; ++i) {
      j.append({{"event", "frame"}, {"i", i}, {"padding", std::string(200, 'x')}});
      if (::write(acks[1], &i, sizeof(i)) != sizeof(i)) _exit(1);
    }
  }
  ::close(acks[1]);
  int last = -1, i = 0;
  while (last < 200 && ::read(acks[0], &i, sizeof(i)) == sizeof(i)) last = i;
  ::kill(child, SIGKILL);
  int status = 0;
  ::waitpid(child, &status, 0);
  ::close(acks[0]);
  REQUIRE(WIFSIGNALED(status));
  const Journal j(file);
  // Every record the child was told is on disk is there, in order, whole.
  REQUIRE(static_cast<int>(j.records().size()) > last);
  for (std::size_t k = 0; k < j.records().size(); ++k) CHECK(j.records()[k]["i"] == static_cast<int>(k));
}

TEST_CASE("Job store: an append the full disk refuses half-way is cut back to the last whole record", "[jobs][storage]") {
  test::TempDir dir;
  const test::SmallFilesystem filesystem(dir.path() / "small", "256k");
  if (!filesystem.mounted()) return;
  const fs::path small = filesystem.path();
  const fs::path file = small / "journal.jsonl";
  std::uintmax_t whole = 0;
  {
    Journal journal(file);
    journal.append({{"event", "job_created"}});
    journal.append({{"event", "field_complete"}, {"field", 1}});
    whole = fs::file_size(file);
    // Most of the space taken by another file, then a record larger than what is left.
    std::ofstream(small / "filler", std::ios::binary) << std::string(200 * 1024, 'f');
    CHECK_THROWS_AS(journal.append({{"event", "field_complete"}, {"padding", std::string(100 * 1024, 'p')}}), StorageError);
    CHECK(fs::file_size(file) == whole);
    fs::remove(small / "filler");
    journal.append({{"event", "field_complete"}, {"field", 2}});
  }
  const Journal reread(file, true);
  CHECK_FALSE(reread.dropped_torn_line());
  REQUIRE(reread.records().size() == 3);
  CHECK(reread.records()[2]["field"] == 2);
}

// A disk that fails (tests/support/failing_writes.hpp): the write refused, or
// accepted and then not stored (the sync fails). Either way the record is not in
// the journal, the journal ends on its last whole record, and the error names the
// file and the errno.
TEST_CASE("Job store: an append the disk fails with an I/O error is a storage error, cut back, and the next one works", "[jobs][storage]") {
  test::TempDir dir;
  const fs::path file = dir.path() / "journal.jsonl";
  const auto calls = GENERATE(test::FailingCalls::Writes, test::FailingCalls::Syncs);
  INFO((calls == test::FailingCalls::Writes ? "the write fails" : "the sync fails"));
  std::uintmax_t whole = 0;
  {
    Journal journal(file);
    journal.append({{"event", "job_created"}});
    whole = fs::file_size(file);
    {
      const test::FailingWrites failing("journal.jsonl", EIO, calls);
      const long before = test::failed_writes();
      try {
        journal.append({{"event", "field_complete"}, {"field", 1}});
        FAIL("the append did not fail");
      } catch (const StorageError& e) {
        CHECK_THAT(e.what(), Catch::Contains(file.string()) && Catch::Contains("Input/output error"));
      }
      CHECK(test::failed_writes() > before);
    }
    CHECK(fs::file_size(file) == whole);
    REQUIRE(journal.records().size() == 1);
    journal.append({{"event", "field_complete"}, {"field", 2}});
  }
  const Journal reread(file, true);
  CHECK_FALSE(reread.dropped_torn_line());
  REQUIRE(reread.records().size() == 2);
  CHECK(reread.records()[1]["field"] == 2);
}

TEST_CASE("Report: the detection capability comes from the plan's POD study, or the report states none",
          "[jobs][pod]") {
  test::TempDir dir;
  config::PlanConfig plan = config::default_plan_settings();
  const ReconstructionSummary nothing;
  ReportInputs inputs;
  inputs.plan = &plan;
  inputs.reconstruction = &nothing;
  const nlohmann::json bare = build_report(inputs);
  CHECK(bare["capability"]["source"] == "none");
  const std::string bare_html = report_html(bare, dir.path(), {});
  CHECK_THAT(bare_html, Catch::Contains("Detection capability") && Catch::Contains("Not stated"));
  CHECK_THAT(bare_html, !Catch::Contains("alt=\"POD curve"));

  // A plot as the study writes it (any PNG will do: the page embeds the file).
  const std::string png("\x89PNG\r\n\x1a\n-a-curve-", 18);
  std::filesystem::create_directories(dir.path() / "pod/plots");
  write_atomically(dir.path() / "pod/plots/air_gap_0.5-1.0mm_pod_hitmiss.png", png);
  config::PodCapability study;
  study.file = dir.path() / "pod/pod.json";
  study.date = "2026-12-25T10:00:00Z";
  study.seed = 11;
  study.inserts_per_kind = 1000;
  study.false_calls_per_m2 = 0.02;
  config::PodBand band;
  band.kind = "air_gap";
  band.depth_from_mm = 0.5;
  band.depth_to_mm = 1.0;
  band.n = 140;
  band.a90_95_mm = 3.42;
  band.method = "29_of_29";
  band.plots = {dir.path() / "pod/plots/air_gap_0.5-1.0mm_pod_hitmiss.png"};
  study.bands = {band};
  plan.pod = study;
  const nlohmann::json report = build_report(inputs);
  const nlohmann::json& c = report["capability"];
  CHECK(c["source"] == "pod_study");
  CHECK(c["seed"] == 11);
  CHECK(c["false_calls_per_m2"] == 0.02);
  REQUIRE(c["bands"].size() == 1);
  CHECK(c["bands"][0]["a90_95_mm"] == 3.42);
  CHECK(c["bands"][0]["a90_95_method"] == "29_of_29");
  const std::string html = report_html(report, dir.path(), {});
  CHECK_THAT(html, Catch::Contains("3.42") && Catch::Contains("2026-12-25T10:00:00Z") && Catch::Contains("29 of 29"));
  CHECK_THAT(html, Catch::Contains("alt=\"POD curve air_gap_0.5-1.0mm_pod_hitmiss.png\" src=\"data:image/png;base64,"));
  CHECK_THAT(html, !Catch::Contains("Not stated"));
}
