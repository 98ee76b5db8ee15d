// A sequencer job over in-process devices, stored by the controller's recorder:
// the job folder holds what ARCHITECTURE.md lays out, the texturing code reads the
// fields back, and the journal is what a resume starts from.
#include <catch2/catch.hpp>

#include <boost/asio/io_context.hpp>

#include <fstream>
#include <mutex>
#include <sstream>
#include <future>
#include <thread>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "config/part_mesh.hpp"
#include "controller/job_recorder.hpp"
#include "reconstruction/pipeline/field_io.hpp"
#include "reconstruction/model/thermal.hpp"
#include "reconstruction/geometry/frames.hpp"
#include "sequencer/sequencer.hpp"
#include "sim/scene/thermal_scene.hpp"
#include "tests/support/event_loop.hpp"
#include "tests/support/eventually.hpp"
#include "tests/support/failing_writes.hpp"
#include "tests/support/field_render.hpp"
#include "tests/support/plate_scene.hpp"
#include "tests/support/scene_devices.hpp"
#include "tests/support/small_filesystem.hpp"
#include "tests/support/temp_dir.hpp"

using namespace thermocell;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

// One field on a 200 x 160 mm plate meshed at 2 mm: a model that builds in a moment.
config::PlanConfig small_plate_plan() {
  config::PlanConfig plan = test::plate_plan({Eigen::Vector3d(0, 0, 0)}, {Eigen::Vector3d(0, 0, 0)}, {0.4, 1, 1, 8});
  plan.part = {config::PartConfig::Kind::FlatPlate, {}, 0, 200, 160, 2, {}};
  return plan;
}

// The end of a job (model and report) through a recorder with a reconstruction pool
// of one worker, its completions run by polling `io`: what the job's finish returned.
drivers::Result<> finish_job(controller::Job& job, const config::PlanConfig& plan, const CameraIntrinsics& intrinsics,
                             const Clock& clock, boost::asio::io_context& io) {
  controller::ReconstructionPool pool(config::pipeline_settings(plan), [&] { return config::build_part_mesh(plan.part); }, intrinsics, 1);
  controller::RecorderOptions options;
  options.intrinsics = intrinsics;
  options.reconstruction = &pool;
  options.plan = &plan;
  options.io = &io;
  controller::StoreRecorder recorder(job, clock, options);
  std::optional<drivers::Result<>> outcome;
  recorder.finish([&](drivers::Result<> r) { outcome = std::move(r); });
  REQUIRE(test::eventually(
      [&] {
        io.restart();
        io.poll();
        return outcome.has_value();
      },
      20000ms));
  return *outcome;
}

// A two-field plate job (fields 10 and 11) run by a sequencer over in-process devices
// around the thermal scene, on a clock 20 times real time, stored by the
// controller's recorder.
struct PlateJob {
  PlateJob()
      : binding(clock),
        devices(loop.io(), clock),
        scene(test::plate_scene(), flange_from_cam, devices.sources(), clock),
        plan(test::plate_plan({Eigen::Vector3d(-40, 0, 0), Eigen::Vector3d(40, 0, 0)},
                              {Eigen::Vector3d(-30, -20, 0), Eigen::Vector3d(30, -20, 0), Eigen::Vector3d(0, 25, 0),
                               Eigen::Vector3d(-25, 25, 0)},
                              {0.4, 1, 1, 8}, 10)),
        store(dir.path() / "jobs"),
        job(store.create(test::source_dir() / "config/plans/demo.yaml", plan.name, {10, 11}, clock.now(), 1797163200)),
        recorder(job, clock, scene.scene().camera.true_intrinsics) {
    devices.attach(scene);
    scene.set_excitation_frequency(0.4);
    sequencer::FieldRunnerSettings settings;
    settings.intrinsics = scene.scene().camera.true_intrinsics;
    settings.flange_from_cam = flange_from_cam;
    sequencer.emplace(loop.io(), sequencer::Sequencer::Devices{devices.robot, devices.lamps, devices.projector, devices.camera},
                      settings, clock);
  }
  ~PlateJob() { stop(); }
  sequencer::SequencerStatus status() {
    sequencer::SequencerStatus s;
    loop.run([&] { s = sequencer->status(); });
    return s;
  }
  // Select, Reset, Start, then wait for `until`.
  void run(PackMlState until) {
    loop.run([&] {
      REQUIRE(sequencer->select(plan, recorder).accepted);
      REQUIRE(sequencer->command(PackMlCommand::Reset).accepted);
    });
    REQUIRE(test::eventually([&] { return status().state == PackMlState::Idle; }, 5000ms));
    loop.run([&] { REQUIRE(sequencer->command(PackMlCommand::Start).accepted); });
    REQUIRE(test::eventually([&] { return status().state == until; }, 20000ms));
  }
  void stop() {
    devices.camera.stop_thread();
    loop.stop();
  }

  const Rigid3d flange_from_cam = test::thesis_flange_from_cam();
  ScaledClock clock{20};
  const ClockBinding binding;
  test::EventLoop loop;
  test::SceneDevices devices;
  sim::ThermalScene scene;
  const config::PlanConfig plan;
  test::TempDir dir;
  controller::JobStore store;
  controller::Job job;
  controller::StoreRecorder recorder;
  std::optional<sequencer::Sequencer> sequencer;
};

}  // namespace

TEST_CASE("Job run: a sequencer job stored field by field, readable by the texturing, resumable", "[jobs]") {
  PlateJob t;
  t.run(PackMlState::Complete);
  t.stop();
  const config::PlanConfig& plan = t.plan;
  controller::JobStore& store = t.store;
  const controller::Job& job = t.job;

  // The folder as ARCHITECTURE.md lays it out, and the texturing reads it.
  for (int id : {10, 11}) {
    const fs::path field = job.dir() / "fields" / std::to_string(id);
    INFO(field.string());
    CHECK(fs::exists(field / "amplitude_0.4.tiff"));
    CHECK(fs::exists(field / "phase_0.4.tiff"));
    CHECK(fs::exists(field / "spots.json"));
    const FieldData back = read_field(field);
    CHECK(back.field_id == id);
    REQUIRE(back.layers.size() == 1);
    CHECK(back.layers[0].phase.cols == 640);
    // The pose stored is the camera's, from the robot's actual pose.
    CHECK((back.camera.cam_from_part.inverse().translation() - plan.fields[static_cast<std::size_t>(id - 10)].base_from_cam.translation())
              .norm() < 1e-6);
    std::ifstream spots_file(field / "spots.json");
    const auto spots = nlohmann::json::parse(spots_file);
    CHECK(spots["spots"].size() == 4);
    for (const auto& s : spots["spots"]) CHECK(s["found"] == true);
  }
  // The journal: created, started, both fields complete, measured, complete; a resume has nothing left.
  const controller::Job reopened = store.open(job.id());
  CHECK(reopened.completed_fields() == std::set<int>{10, 11});
  CHECK(reopened.last_event() == "complete");
  const auto jobs = store.list();
  REQUIRE(jobs.size() == 1);
  CHECK_FALSE(jobs[0].resumable);
}

TEST_CASE("Job run: the live page's model grows with each field, and the job's end writes report.html", "[jobs][web]") {
  PlateJob t;
  t.run(PackMlState::Complete);
  t.stop();
  const CameraIntrinsics intrinsics = t.scene.scene().camera.true_intrinsics;
  config::PlanConfig plan = t.plan;
  plan.part = small_plate_plan().part;  // the plate the scene renders, meshed at 2 mm
  const Mesh mesh = config::build_part_mesh(plan.part);
  std::mutex mutex;
  std::vector<std::shared_ptr<const controller::ModelPreview>> previews;
  {
    controller::ReconstructionPool pool(config::pipeline_settings(plan), [&] { return config::build_part_mesh(plan.part); }, intrinsics, 2);
    pool.set_preview_sink(t.job.id(), [&](std::shared_ptr<const controller::ModelPreview> p) {
      const std::lock_guard lock(mutex);
      previews.push_back(std::move(p));
    });
    for (int id : {10, 11}) pool.add_field(t.job.dir() / "fields" / std::to_string(id));
    REQUIRE(test::eventually([&] { return pool.fields_reconstructed() == 2 && pool.idle(); }, 20000ms));
  }
  // Two workers: the first field's preview may be dropped when the second's, taken
  // later, is handed over first; never is an older one handed over after a newer.
  REQUIRE(!previews.empty());
  REQUIRE(previews.size() <= 2);
  CHECK(previews.back()->fields == 2);
  std::size_t grey_before = mesh.vertices.size();
  for (std::size_t i = 0; i < previews.size(); ++i) {
    const controller::ModelPreview& p = *previews[i];
    CHECK(p.job == t.job.id());
    CHECK(p.fields == i + 3 - previews.size());
    CHECK((p.last_field == 10 || p.last_field == 11));
    CHECK(p.vertices == mesh.vertices.size());
    CHECK(p.mesh->size() == 12 * mesh.vertices.size() + 12 * mesh.triangles.size());
    REQUIRE(p.layers.size() == 1);
    CHECK(p.layers[0].depth_mm == Approx(thermal_diffusion_length_mm(plan.diffusivity_mm2_s, 0.4)));
    REQUIRE(p.layers[0].rgb.size() == 3 * mesh.vertices.size());
    std::size_t grey = 0;
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
      const auto* c = reinterpret_cast<const unsigned char*>(p.layers[0].rgb.data()) + 3 * v;
      if (c[0] == 128 && c[1] == 128 && c[2] == 128) ++grey;
    }
    // Two fields cover more of the plate than one, and neither all of it.
    CHECK(grey > 0);
    CHECK(grey < mesh.vertices.size());
    CHECK(grey < grey_before);
    grey_before = grey;
    REQUIRE(p.field_images.size() == 2);
    CHECK(p.field_images[0].first == "amplitude 0.4 Hz");
    CHECK(p.field_images[1].first == "phase 0.4 Hz");
    const std::string& png = p.field_images[1].second;
    const cv::Mat decoded = cv::imdecode(std::vector<unsigned char>(png.begin(), png.end()), cv::IMREAD_COLOR);
    CHECK(decoded.cols == 640);
  }

  boost::asio::io_context io;
  REQUIRE(finish_job(t.job, plan, intrinsics, t.clock, io));
  std::ifstream in(t.job.dir() / "report.html");
  const std::string html((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  CHECK_THAT(html, Catch::Contains("Thermographic inspection report") && Catch::Contains(t.job.id()) &&
                       Catch::Contains("<h2>Defects</h2>") && Catch::Contains("Examiner") && Catch::Contains("Approver"));
  std::ostringstream overview;
  overview.precision(2);
  overview << std::fixed << "overview_" << thermal_diffusion_length_mm(plan.diffusivity_mm2_s, 0.4) << "mm.png";
  CHECK(fs::exists(t.job.dir() / "model" / overview.str()));
  CHECK_THAT(html, Catch::Contains("data:image/png;base64,"));  // that overview, inside the page
  CHECK_FALSE(fs::exists(t.job.dir() / "report.pdf"));  // the recorder's default: not printed
}

// A disk that fails while a field is stored (tests/support/failing_writes.hpp), at
// each kind of the field's files and at the journal record that completes it: the
// field is not complete, the job aborts with a storage fault that names the file
// and the errno, the lamps are dark at the device, and once the disk works the
// same job resumes and completes. Every write of the product goes through the two
// calls the shim fails (core/durable_file.cpp, the journal's append).
TEST_CASE("Job run: an I/O error on any of a field's files aborts safe with a storage fault, and the job resumes", "[jobs][storage]") {
  struct Case {
    const char* file;
    test::FailingCalls calls;
  };
  const Case c = GENERATE(Case{"amplitude_0.4.tiff", test::FailingCalls::WritesAndSyncs}, Case{"pose.json", test::FailingCalls::Writes},
                          Case{"spots.json", test::FailingCalls::Syncs}, Case{"journal.jsonl", test::FailingCalls::Syncs});
  INFO(c.file);
  PlateJob t;
  {
    const test::FailingWrites failing(c.file, EIO, c.calls);
    const long failed = test::failed_writes();
    t.run(PackMlState::Aborted);
    CHECK(test::failed_writes() > failed);
  }
  const sequencer::SequencerStatus aborted = t.status();
  INFO(aborted.stop_reason());
  REQUIRE(aborted.stop);
  CHECK(aborted.stop->source == FaultSource::Storage);
  CHECK_THAT(aborted.stop_reason(), Catch::Contains("field 10 not stored") && Catch::Contains(c.file) &&
                                        Catch::Contains("Input/output error"));
  CHECK(t.devices.lamps.power(t.clock.now()) == 0);  // the device's own state, not what the sequencer believes
  CHECK(t.store.open(t.job.id()).completed_fields().empty());

  t.loop.run([&] { REQUIRE(t.sequencer->command(PackMlCommand::Clear).accepted); });
  REQUIRE(test::eventually([&] { return t.status().state == PackMlState::Stopped; }, 5000ms));
  t.run(PackMlState::Complete);
  t.stop();
  CHECK(t.store.open(t.job.id()).completed_fields() == std::set<int>{10, 11});
  for (int id : {10, 11}) CHECK(read_field(t.job.dir() / "fields" / std::to_string(id)).layers.size() == 1);
}

// A Completing timeout, then a new job: the controller replaces the recorder (and
// its job and plan) while the old model still builds. The build's completion must
// find nothing of the recorder's and record nothing; a recorder kept gets it.
TEST_CASE("Job run: a recorder given up while its model builds is not reached by the build", "[jobs]") {
  const config::PlanConfig plan = small_plate_plan();
  const CameraIntrinsics intrinsics = test::plate_scene().camera.true_intrinsics;
  SteadyClock clock;
  test::TempDir dir;
  controller::JobStore store(dir.path() / "jobs");
  boost::asio::io_context io;  // run only after the recorder is gone
  for (const bool kept : {false, true}) {
    INFO((kept ? "recorder kept" : "recorder given up"));
    auto pool = std::make_unique<controller::ReconstructionPool>(config::pipeline_settings(plan), [&] { return config::build_part_mesh(plan.part); }, intrinsics, 1);
    auto job = std::make_unique<controller::Job>(
        store.create(test::source_dir() / "config/plans/demo.yaml", plan.name, {1}, clock.now(), kept ? 1797163201 : 1797163200));
    const fs::path job_dir = job->dir();
    controller::RecorderOptions options;
    options.intrinsics = intrinsics;
    options.reconstruction = pool.get();
    options.plan = &plan;
    options.io = &io;
    auto recorder = std::make_unique<controller::StoreRecorder>(*job, clock, options);
    int completions = 0;
    recorder->finish([&](drivers::Result<>) { ++completions; });
    if (!kept) {
      recorder.reset();
      job.reset();
    }
    pool.reset();  // joins the build, whose completion is now queued on the loop
    io.restart();
    io.run();
    CHECK(completions == (kept ? 1 : 0));
    // The build itself ran to its end either way: the job's folder has its report.
    CHECK(fs::exists(job_dir / "report.json"));
  }
}

// The part is meshed on a worker, not on the loop that asks for the pool: a mesh
// that cannot be built is reported from there, and the model's build fails with it.
TEST_CASE("Job run: a part that cannot be meshed is reported by the pool, and no model is built", "[jobs]") {
  config::PlanConfig plan = test::plate_plan({Eigen::Vector3d(0, 0, 0)}, {Eigen::Vector3d(0, 0, 0)}, {0.4, 1, 1, 8});
  const std::thread::id caller = std::this_thread::get_id();
  std::promise<std::pair<std::string, std::thread::id>> reported;
  controller::ReconstructionPool pool(
      config::pipeline_settings(plan), []() -> Mesh { throw std::runtime_error("part.stl: triangle 7 of 12 truncated"); },
      test::plate_scene().camera.true_intrinsics, 2,
      [&](const std::string& reason) { reported.set_value({reason, std::this_thread::get_id()}); });
  auto report = reported.get_future();
  REQUIRE(report.wait_for(5s) == std::future_status::ready);
  const auto [reason, thread] = report.get();
  CHECK_THAT(reason, Catch::Contains("could not be meshed") && Catch::Contains("part.stl: triangle 7 of 12 truncated"));
  CHECK(thread != caller);

  test::TempDir dir;
  std::promise<std::string> built;
  pool.finish(dir.path() / "model", [&](std::optional<ReconstructionSummary> summary, std::optional<Fault> error) {
    built.set_value(summary ? std::string("built") : error ? error->to_string() : std::string("no summary, no fault"));
  });
  auto outcome = built.get_future();
  REQUIRE(outcome.wait_for(5s) == std::future_status::ready);
  CHECK_THAT(outcome.get(), Catch::Contains("part.stl: triangle 7 of 12 truncated"));
}

// On a small filesystem of the test's own (tests/support/small_filesystem.hpp), with
// room for the journal's records but not for the model's files.
TEST_CASE("Job run: a full disk at the model is a storage fault, and the model is built once space is back", "[jobs][storage]") {
  test::TempDir dir;
  const test::SmallFilesystem filesystem(dir.path() / "jobs", "4m");
  if (!filesystem.mounted()) return;
  const config::PlanConfig plan = small_plate_plan();
  const CameraIntrinsics intrinsics = test::plate_scene().camera.true_intrinsics;
  SteadyClock clock;
  controller::JobStore store(filesystem.path());
  controller::Job job = store.create(test::source_dir() / "config/plans/demo.yaml", plan.name, {1}, clock.now(), 1797163200);
  {
    std::ofstream(filesystem.path() / "reserve", std::ios::binary) << std::string(64 * 1024, 'r');
    std::ofstream filler(filesystem.path() / "filler", std::ios::binary);
    const std::string chunk(64 * 1024, 'x');
    while (filler.write(chunk.data(), static_cast<std::streamsize>(chunk.size())) && filler.flush()) {
    }
  }
  fs::remove(filesystem.path() / "reserve");

  boost::asio::io_context io;
  const auto finish = [&] { return finish_job(job, plan, intrinsics, clock, io); };
  const drivers::Result<> full = finish();
  REQUIRE_FALSE(full.ok());
  INFO(full.error().to_string());
  CHECK(full.error().source == FaultSource::Storage);
  CHECK_THAT(full.error().to_string(), Catch::Contains("No space left on device"));
  CHECK_FALSE(fs::exists(job.dir() / "report.json"));
  CHECK(store.open(job.id()).last_event() != "report");

  fs::remove(filesystem.path() / "filler");
  const drivers::Result<> again = finish();
  CHECK(again.ok());
  CHECK(fs::exists(job.dir() / "report.json"));
  CHECK(store.open(job.id()).last_event() == "report");
}

// The last writes of a job, each failing alone (tests/support/failing_writes.hpp):
// the report refused for want of space while the model was written, or one of the
// model's files failing with an I/O error. The job is not finished (no report, no
// "report" record) and is, once the disk works.
TEST_CASE("Job run: a full disk at the report alone, or an I/O error at a model file, is a storage fault, and the job finishes after", "[jobs][storage]") {
  struct Case {
    const char* file;
    int error;
    const char* message;
  };
  const Case c = GENERATE(Case{"report.json", ENOSPC, "No space left on device"}, Case{"model.glb", EIO, "Input/output error"},
                          Case{"layers_", EIO, "Input/output error"});
  INFO(c.file);
  const config::PlanConfig plan = small_plate_plan();
  const CameraIntrinsics intrinsics = test::plate_scene().camera.true_intrinsics;
  SteadyClock clock;
  test::TempDir dir;
  controller::JobStore store(dir.path() / "jobs");
  controller::Job job = store.create(test::source_dir() / "config/plans/demo.yaml", plan.name, {1}, clock.now(), 1797163200);
  boost::asio::io_context io;
  const auto finish = [&] { return finish_job(job, plan, intrinsics, clock, io); };
  {
    const test::FailingWrites failing(c.file, c.error);
    const drivers::Result<> failed = finish();
    REQUIRE_FALSE(failed.ok());
    INFO(failed.error().to_string());
    CHECK(failed.error().source == FaultSource::Storage);
    CHECK_THAT(failed.error().to_string(), Catch::Contains(c.file) && Catch::Contains(c.message));
  }
  CHECK_FALSE(fs::exists(job.dir() / "report.json"));
  CHECK(store.open(job.id()).last_event() != "report");
  if (std::string(c.file) == "report.json") CHECK(fs::exists(job.dir() / "model" / "model.glb"));  // the report alone failed

  const drivers::Result<> again = finish();
  CHECK(again.ok());
  CHECK(fs::exists(job.dir() / "report.json"));
  CHECK(fs::exists(job.dir() / "model" / "model.glb"));
  CHECK(store.open(job.id()).last_event() == "report");
}
