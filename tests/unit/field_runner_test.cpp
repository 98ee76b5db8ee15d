// One field through the field runner, with in-process devices around the thermal
// scene: the laser spots are found where the points project, the lock-in images
// show the shallow defect, and every failure ends with the lamps off and the
// projector dark.
#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>
#include <set>

#include "config/load.hpp"
#include "reconstruction/geometry/frames.hpp"
#include "sequencer/field_runner.hpp"
#include "sim/scene/thermal_scene.hpp"
#include "tests/support/event_loop.hpp"
#include "tests/support/field_render.hpp"
#include "tests/support/plate_scene.hpp"
#include "tests/support/scene_devices.hpp"

using namespace thermocell;
using namespace std::chrono_literals;

namespace {

const Rigid3d kFlangeFromCam = test::thesis_flange_from_cam();

config::PlanConfig plate_plan() {
  // One field over D1, five points around it; 0.4 Hz: mu = 0.56 mm, 20 frames a period.
  return test::plate_plan({Eigen::Vector3d(-40, 0, 0)},
                          {Eigen::Vector3d(-30, -20, 0), Eigen::Vector3d(30, -20, 0), Eigen::Vector3d(0, 0, 0),
                           Eigen::Vector3d(-30, 25, 0), Eigen::Vector3d(30, 25, 0)},
                          {0.4, 1, 2, 8}, 7, 2);
}

// The runner, its devices and the scene, on one event loop with a clock 20x real time.
struct Bench {
  Bench()
      : clock(20), binding(clock), devices(loop.io(), clock),
        scene(scene_config(), kFlangeFromCam, devices.sources(), clock) {
    devices.attach(scene);
    scene.set_excitation_frequency(0.4);
    sequencer::FieldRunnerSettings settings;
    settings.intrinsics = scene.scene().camera.true_intrinsics;
    settings.flange_from_cam = kFlangeFromCam;
    runner.emplace(loop.io(), sequencer::FieldRunner::Devices{devices.robot, devices.lamps, devices.projector, devices.camera},
                   settings, clock);
  }
  ~Bench() {
    devices.camera.stop_thread();
    loop.stop();
  }
  static config::SceneConfig scene_config() {
    config::SceneConfig s = test::plate_scene();
    s.camera.netd_mk = 10;
    return s;
  }
  drivers::Result<sequencer::FieldResult> run(const config::PlanConfig& plan) {
    return loop.call<sequencer::FieldResult>([&](auto done) { runner->run(plan, plan.fields[0], recorder, done); });
  }

  ScaledClock clock;
  ClockBinding binding;
  test::EventLoop loop;
  test::SceneDevices devices;
  sim::ThermalScene scene;
  std::optional<sequencer::FieldRunner> runner;
  struct : sequencer::JobRecorder {
    std::set<int> completed_fields() override { return {}; }
    void event(const sequencer::JobEvent&) override {}
    void persist(const sequencer::FieldResult&, drivers::Completion<> d) override { d(drivers::Done{}); }
    void finish(drivers::Completion<> d) override { d(drivers::Done{}); }
  } recorder;
};

}  // namespace

TEST_CASE("Field runner: move, reference points and lock-in produce spots at their pixels and defect images", "[field]") {
  Bench bench;
  const config::PlanConfig plan = plate_plan();
  const auto r = bench.run(plan);
  REQUIRE(r.ok());
  const sequencer::FieldResult& field = r.value();
  CHECK(field.field_id == 7);
  CHECK(bench.devices.robot.moves == 1);
  // The robot stands where the plan puts the camera: base_from_cam from its pose matches.
  CHECK((field.base_from_cam_robot.translation() - plan.fields[0].base_from_cam.translation()).norm() < 1e-6);

  REQUIRE(field.spots.size() == 5);
  for (const auto& spot : field.spots) {
    INFO("reference point " << spot.index);
    REQUIRE(spot.detection.found);
    const auto truth = bench.scene.true_pixel_of(spot.point_in_part, bench.clock.now());
    REQUIRE(truth);
    CHECK((spot.detection.spot.pixel - *truth).norm() < 0.3);
  }
  CHECK(bench.devices.projector.marks().empty());  // dark after the last point

  REQUIRE(field.lockin.size() == 1);
  const LockInResult& lockin = field.lockin[0].result;
  REQUIRE(lockin.valid);
  CHECK(lockin.stats.frames_used >= 30);
  CHECK(bench.devices.lamps.on == false);
  CHECK(bench.devices.lamps.offs == 1);
  // D1 (0.4 mm, 0.7 mu) in view: its phase differs clearly from the sound plate next to it.
  const auto d1 = bench.scene.true_pixel_of(bench.scene.scene().defects[0].center_in_part, bench.clock.now());
  const auto sound = bench.scene.true_pixel_of(Eigen::Vector3d(-40, -30, 0), bench.clock.now());
  REQUIRE(d1);
  REQUIRE(sound);
  const auto phase = [&](const Eigen::Vector2d& px) {
    return static_cast<double>(lockin.phase[static_cast<std::size_t>(std::lround(px.y())) * lockin.width + std::lround(px.x())]);
  };
  const double contrast_deg = std::abs(std::remainder(phase(*d1) - phase(*sound), 2 * std::numbers::pi)) * 180 / std::numbers::pi;
  CHECK(contrast_deg > 10);
}

TEST_CASE("Field runner: a failing device ends the field with its error, lamps off and projector dark", "[field]") {
  SECTION("lamps refuse to start") {
    Bench bench;
    bench.devices.lamps.refuse_start = true;
    const auto r = bench.run(plate_plan());
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().source == FaultSource::Lamps);
    CHECK(r.error().status == FaultStatus::DeviceFault);
    CHECK(bench.devices.lamps.offs >= 1);
    CHECK(bench.devices.projector.marks().empty());
    CHECK_FALSE(bench.devices.camera.streaming);
  }
  SECTION("a frame lost during the lock-in run") {
    Bench bench;
    bench.devices.camera.lose_frame_at = 10;
    const auto r = bench.run(plate_plan());
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().source == FaultSource::Camera);
    CHECK_THAT(r.error().detail, Catch::Contains("lost"));
    CHECK(bench.devices.lamps.on == false);
    CHECK_FALSE(bench.devices.camera.streaming);
  }
  SECTION("lamps that acknowledge the start and stay dark") {
    Bench bench;
    bench.devices.lamps.dark = true;
    const auto r = bench.run(plate_plan());
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().source == FaultSource::Lamps);
    CHECK(r.error().status == FaultStatus::MeasurementVoid);
    CHECK_THAT(r.error().detail, Catch::Contains("no lamp modulation"));
    CHECK(bench.devices.lamps.on == false);
    CHECK_FALSE(bench.devices.camera.streaming);
  }
  SECTION("the robot creeps during the lock-in run") {
    Bench bench;
    bench.devices.robot.creep_mm = 0.3;
    const auto r = bench.run(plate_plan());
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().source == FaultSource::Robot);
    CHECK_THAT(r.error().detail, Catch::Contains("moved during the lock-in run"));
    CHECK(bench.devices.lamps.on == false);
  }
}
