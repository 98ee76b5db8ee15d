// The sequencer over in-process devices and the thermal scene: whole jobs, Hold,
// Abort, a device fault, and a resume that measures only the fields not done.
#include <catch2/catch.hpp>

#include <mutex>
#include <set>

#include "reconstruction/geometry/frames.hpp"
#include "sequencer/sequencer.hpp"
#include "sim/scene/thermal_scene.hpp"
#include "tests/support/event_loop.hpp"
#include "tests/support/eventually.hpp"
#include "tests/support/field_render.hpp"
#include "tests/support/plate_scene.hpp"
#include "tests/support/scene_devices.hpp"

using namespace thermocell;
using namespace std::chrono_literals;
using test::eventually;
using S = PackMlState;
using C = PackMlCommand;

namespace {

const Rigid3d kFlangeFromCam = test::thesis_flange_from_cam();

config::PlanConfig two_field_plan() {
  return test::plate_plan({Eigen::Vector3d(-40, 0, 0), Eigen::Vector3d(40, 0, 0)},
                          {Eigen::Vector3d(-30, -20, 0), Eigen::Vector3d(30, -20, 0), Eigen::Vector3d(0, 0, 0),
                           Eigen::Vector3d(-30, 25, 0), Eigen::Vector3d(30, 25, 0)},
                          {0.4, 1, 1, 8});
}

// What the controller's job store does, in memory.
struct MemoryRecorder final : sequencer::JobRecorder {
  std::set<int> completed_fields() override {
    const std::lock_guard lock(mutex);
    return done;
  }
  void event(const sequencer::JobEvent& e) override {
    const std::lock_guard lock(mutex);
    events.push_back(std::string(to_string(e.kind)) + ": " + e.detail);
  }
  void persist(const sequencer::FieldResult& field, drivers::Completion<> d) override {
    {
      const std::lock_guard lock(mutex);
      done.insert(field.field_id);
      spots_found += static_cast<int>(std::count_if(field.spots.begin(), field.spots.end(),
                                                    [](const auto& s) { return s.detection.found; }));
    }
    d(drivers::Done{});
  }
  void finish(drivers::Completion<> d) override {
    if (hang_finish) {
      held_finish = std::move(d);  // a reconstruction that never ends
      return;
    }
    finished = true;
    d(drivers::Done{});
  }
  std::optional<Fault> storage_problem() override {
    const std::lock_guard lock(mutex);
    if (fields_before_full >= 0 && static_cast<int>(done.size()) >= fields_before_full) {
      return Fault{FaultSource::Storage, FaultStatus::Refused, "disk full (test)"};
    }
    return std::nullopt;
  }
  int fields_before_full = -1;  // the "disk" is full once this many fields are stored
  bool hang_finish = false;
  drivers::Completion<> held_finish;
  std::mutex mutex;
  std::set<int> done;
  std::vector<std::string> events;
  int spots_found = 0;
  std::atomic<bool> finished{false};
};

struct Cell {
  Cell() : clock(20), binding(clock), devices(loop.io(), clock), scene(test::plate_scene(), kFlangeFromCam, devices.sources(), clock) {
    devices.attach(scene);
    scene.set_excitation_frequency(0.4);
    sequencer::FieldRunnerSettings settings;
    settings.intrinsics = scene.scene().camera.true_intrinsics;
    settings.flange_from_cam = kFlangeFromCam;
    sequencer.emplace(loop.io(),
                      sequencer::Sequencer::Devices{devices.robot, devices.lamps, devices.projector, devices.camera},
                      settings, clock);
  }
  ~Cell() {
    devices.camera.stop_thread();
    loop.stop();
  }
  sequencer::Transition command(C c) {
    sequencer::Transition t;
    loop.run([&] { t = sequencer->command(c); });
    return t;
  }
  sequencer::SequencerStatus status() {
    sequencer::SequencerStatus s;
    loop.run([&] { s = sequencer->status(); });
    return s;
  }
  bool reaches(S state, std::chrono::milliseconds timeout = 10000ms) {
    return eventually([&] { return status().state == state; }, timeout);
  }
  void select(const config::PlanConfig& plan, MemoryRecorder& recorder) {
    loop.run([&] { REQUIRE(sequencer->select(plan, recorder).accepted); });
  }
  // Selects the plan, resets to Idle and starts.
  void start_job(const config::PlanConfig& plan, MemoryRecorder& recorder) {
    select(plan, recorder);
    REQUIRE(command(C::Reset).accepted);
    REQUIRE(reaches(S::Idle));
    REQUIRE(command(C::Start).accepted);
  }

  ScaledClock clock;
  ClockBinding binding;
  test::EventLoop loop;
  test::SceneDevices devices;
  sim::ThermalScene scene;
  std::optional<sequencer::Sequencer> sequencer;
};

}  // namespace

TEST_CASE("Sequencer: a whole job, Reset to Complete, every field measured and persisted", "[sequencer]") {
  Cell cell;
  MemoryRecorder recorder;
  CHECK_FALSE(cell.command(C::Start).accepted);  // no plan, and Stopped anyway
  cell.start_job(two_field_plan(), recorder);
  REQUIRE(cell.reaches(S::Complete, 20000ms));
  CHECK(recorder.done == std::set<int>{1, 2});
  CHECK(recorder.finished);
  CHECK(recorder.spots_found == 10);
  CHECK(cell.status().fields_done == 2);
  CHECK(cell.devices.robot.moves == 2);
  CHECK_FALSE(cell.devices.lamps.on);
}

TEST_CASE("Sequencer: Hold lets the current field finish, Unhold goes on", "[sequencer]") {
  Cell cell;
  MemoryRecorder recorder;
  cell.start_job(two_field_plan(), recorder);
  REQUIRE(eventually([&] { return cell.devices.lamps.on.load(); }, 10000ms));  // field 1 in lock-in
  REQUIRE(cell.command(C::Hold).accepted);
  REQUIRE(cell.reaches(S::Held, 10000ms));
  CHECK(cell.status().fields_done == 1);  // field 1 finished, field 2 not started
  CHECK(cell.devices.robot.moves == 1);
  REQUIRE(cell.command(C::Unhold).accepted);
  REQUIRE(cell.reaches(S::Complete, 20000ms));
  CHECK(recorder.done == std::set<int>{1, 2});
}

TEST_CASE("Sequencer: Abort is immediate and leaves lamps off and the projector dark", "[sequencer]") {
  Cell cell;
  MemoryRecorder recorder;
  cell.start_job(two_field_plan(), recorder);
  REQUIRE(eventually([&] { return cell.devices.lamps.on.load(); }, 10000ms));
  REQUIRE(cell.command(C::Abort).accepted);
  REQUIRE(cell.reaches(S::Aborted, 3000ms));
  CHECK_FALSE(cell.devices.lamps.on);
  CHECK(cell.devices.projector.marks().empty());
  CHECK_FALSE(cell.devices.camera.streaming);
  CHECK(recorder.done.empty());  // the field in progress is not counted
  REQUIRE(cell.status().stop);
  CHECK(cell.status().stop->source == FaultSource::Operator);
  CHECK(cell.status().stop->status == FaultStatus::Cancelled);
  CHECK_FALSE(cell.command(C::Reset).accepted);  // Clear first
}

TEST_CASE("Sequencer: a device fault aborts with its reason, the resumed job measures only the rest", "[sequencer]") {
  Cell cell;
  MemoryRecorder recorder;
  cell.start_job(two_field_plan(), recorder);
  // Field 1 is done, then the lamps refuse for field 2.
  REQUIRE(eventually([&] { return cell.status().fields_done == 1; }, 10000ms));
  cell.loop.run([&] { cell.devices.lamps.refuse_start = true; });
  REQUIRE(cell.reaches(S::Aborted, 10000ms));
  REQUIRE(cell.status().stop);
  CHECK(cell.status().stop->source == FaultSource::Lamps);
  CHECK_THAT(cell.status().stop_reason(), Catch::Contains("over-temperature"));
  CHECK_FALSE(cell.devices.lamps.on);
  CHECK(recorder.done == std::set<int>{1});
  // The operator clears, resets and starts again: only field 2 is measured.
  cell.loop.run([&] { cell.devices.lamps.refuse_start = false; });
  REQUIRE(cell.command(C::Clear).accepted);
  REQUIRE(cell.reaches(S::Stopped));
  REQUIRE(cell.command(C::Reset).accepted);
  REQUIRE(cell.reaches(S::Idle));
  const int moves_before = cell.devices.robot.moves;
  REQUIRE(cell.command(C::Start).accepted);
  REQUIRE(cell.reaches(S::Complete, 20000ms));
  CHECK(cell.devices.robot.moves == moves_before + 1);
  CHECK(recorder.done == std::set<int>{1, 2});
  const std::lock_guard lock(recorder.mutex);
  CHECK(std::find(recorder.events.begin(), recorder.events.end(), "resumed: 1 fields to measure") != recorder.events.end());
}

TEST_CASE("Sequencer: Completing has a deadline, the job aborts with every field kept and resumes", "[sequencer]") {
  Cell cell;
  cell.loop.run([&] { cell.sequencer->set_completing_deadline({200ms, 0ms}); });
  MemoryRecorder recorder;
  recorder.hang_finish = true;
  cell.start_job(two_field_plan(), recorder);
  REQUIRE(cell.reaches(S::Aborted, 20000ms));
  const auto status = cell.status();
  REQUIRE(status.stop);
  CHECK(status.stop->source == FaultSource::Reconstruction);
  CHECK(status.stop->status == FaultStatus::Timeout);
  CHECK_THAT(status.stop_reason(), Catch::Contains("not ready within"));
  CHECK(recorder.done == std::set<int>{1, 2});
  CHECK_FALSE(recorder.finished);
  CHECK_FALSE(cell.devices.lamps.on);
  const int moves = cell.devices.robot.moves;

  // Resumed: nothing left to measure, Completing again, and this time it finishes.
  recorder.hang_finish = false;
  REQUIRE(cell.command(C::Clear).accepted);
  REQUIRE(cell.reaches(S::Stopped));
  cell.select(two_field_plan(), recorder);
  REQUIRE(cell.command(C::Reset).accepted);
  REQUIRE(cell.reaches(S::Idle));
  REQUIRE(cell.command(C::Start).accepted);
  REQUIRE(cell.reaches(S::Complete, 20000ms));
  CHECK(recorder.finished);
  CHECK(cell.devices.robot.moves == moves);
}

TEST_CASE("Sequencer: too little free space holds the job before the next field, Unhold goes on", "[sequencer]") {
  Cell cell;
  MemoryRecorder recorder;
  {
    const std::lock_guard lock(recorder.mutex);
    recorder.fields_before_full = 1;
  }
  cell.start_job(two_field_plan(), recorder);
  REQUIRE(cell.reaches(S::Held, 20000ms));
  const sequencer::SequencerStatus held = cell.status();
  CHECK(held.fields_done == 1);
  CHECK(cell.devices.robot.moves == 1);  // field 2 never started
  REQUIRE(held.stop);
  CHECK(held.stop->source == FaultSource::Storage);
  CHECK_FALSE(cell.devices.lamps.on);
  {
    const std::lock_guard lock(recorder.mutex);
    recorder.fields_before_full = -1;  // space is back
  }
  REQUIRE(cell.command(C::Unhold).accepted);
  REQUIRE(cell.reaches(S::Complete, 20000ms));
  CHECK(recorder.done == std::set<int>{1, 2});
}
