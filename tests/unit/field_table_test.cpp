// The field runner's transition table, one event at a time: scripted devices hold
// every completion, a ManualClock moves only when told, and nobody runs the event
// loop, so each test sets the machine into a state and fires a single event.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <numbers>

#include "sequencer/field_runner.hpp"
#include "tests/support/scripted_devices.hpp"
#include "tests/support/temp_dir.hpp"

using namespace thermocell;
using namespace std::chrono_literals;
using sequencer::FieldState;
using S = FieldState;

namespace {

config::PlanConfig two_point_plan() {
  config::PlanConfig plan;
  plan.name = "table";
  plan.pose_method = config::PoseMethod::Pnp;
  plan.excitation = {40, 50};
  // 0.5 Hz at 20 frames/s: t0 + 2 s to t0 + 4 s is the window, 40 frames a period.
  plan.lockin = {{0.5, 1, 1, 20}, {0.25, 1, 1, 20}};
  plan.frames_per_reference_point = 2;
  config::FieldPlan field;
  field.id = 3;
  field.reference_points_in_part = {Eigen::Vector3d(0, 0, 550), Eigen::Vector3d(10, 0, 550)};
  plan.fields = {field};
  return plan;
}

// The machine between its scripted devices, on a loop nobody runs.
struct Table {
  explicit Table(config::PlanConfig p = two_point_plan()) : plan(std::move(p)) {
    sequencer::FieldRunnerSettings s;
    s.intrinsics.width_px = 8;
    s.intrinsics.height_px = 6;
    s.intrinsics.fx = s.intrinsics.fy = 10;
    s.intrinsics.cx = 4;
    s.intrinsics.cy = 3;
    s.margin = 30s;
    s.safe_margin = 5s;
    s.demodulate_off_loop = false;  // the loop never runs: the verdict is taken at once
    runner.emplace(io, devices.devices(), s, clock);
  }

  void start() {
    runner->run(plan, plan.fields[0], devices.recorder, [this](drivers::Result<sequencer::FieldResult> r) {
      ++completions;
      if (r.ok()) {
        result = r.value();
      } else {
        fault = r.error();
      }
    });
  }

  // Feeds the running lock-in stream a whole window of frames, a sine in every pixel.
  void feed_window() {
    REQUIRE(devices.camera.sink != nullptr);
    const config::LockInStep& step = plan.lockin[lockin_step];
    const double seconds = (step.transient_periods + step.measurement_periods) / step.frequency_hz + 0.2;
    std::vector<std::uint16_t> pixels(48);
    for (int i = 0; i <= static_cast<int>(seconds * step.frame_rate_hz); ++i) {
      const double t = i / step.frame_rate_hz;
      for (std::size_t p = 0; p < pixels.size(); ++p) {
        pixels[p] = static_cast<std::uint16_t>(1000 + 100 * std::cos(2 * std::numbers::pi * step.frequency_hz * t - 0.1 * static_cast<double>(p)));
      }
      drivers::FrameView f{pixels.data(), 8, 6, 8, next_frame_id++, 0, t0 + std::chrono::duration_cast<Clock::duration>(
                                                                               std::chrono::duration<double>(t))};
      devices.camera.sink->on_frame(f);
    }
  }

  // Completes, with success, whatever the current state waits for.
  void advance() {
    switch (runner->state()) {
      case S::Move: {
        drivers::MoveDone m;
        m.base_from_tool_actual = devices.robot.target;
        devices.robot.moved.complete(m);
        return;
      }
      case S::BackgroundBlank:
      case S::PointProject:
      case S::PointBlank:
      case S::CleanupProjector: devices.projector.answered.complete(); return;
      case S::BackgroundGrab:
      case S::PointGrab: {
        drivers::AveragedFrame f;
        f.width = 8;
        f.height = 6;
        f.pixels.assign(48, 100.f);
        f.frames = 2;
        devices.camera.grabbed.complete(f);
        return;
      }
      case S::StreamOn: devices.camera.started.complete(); return;
      case S::LampsOn:
        t0 = clock.now();
        devices.lamps.started.complete(drivers::ExcitationStarted{t0});
        return;
      case S::Record:
        feed_window();
        runner->tick();
        ++lockin_step;
        return;
      case S::LampsOff:
      case S::CleanupLamps: devices.lamps.offed.complete(); return;
      case S::StreamOff:
      case S::CleanupStream: devices.camera.stopped.complete(); return;
      case S::Persist: devices.recorder.persisted.complete(); return;
      case S::StillnessCheck:
      case S::Idle: FAIL("nothing to advance in " << to_string(runner->state())); return;
    }
  }

  // Advances until the machine is in `state` (the `occurrence`-th time it gets there).
  void advance_to(FieldState state, int occurrence = 1) {
    for (int guard = 0; guard < 100; ++guard) {
      if (runner->state() == state && --occurrence == 0) return;
      if (runner->state() == state) {
        advance();
        continue;
      }
      advance();
    }
    FAIL("never reached " << to_string(state));
  }

  // Fails the operation the current state waits for with a device fault.
  void fail_current(const Fault& f) {
    switch (runner->state()) {
      case S::Move: devices.robot.moved.fail(f); return;
      case S::BackgroundBlank:
      case S::PointProject:
      case S::PointBlank: devices.projector.answered.fail(f); return;
      case S::BackgroundGrab:
      case S::PointGrab: devices.camera.grabbed.fail(f); return;
      case S::StreamOn: devices.camera.started.fail(f); return;
      case S::LampsOn: devices.lamps.started.fail(f); return;
      case S::LampsOff: devices.lamps.offed.fail(f); return;
      case S::StreamOff: devices.camera.stopped.fail(f); return;
      case S::Persist: devices.recorder.persisted.fail(f); return;
      default: FAIL("no operation to fail in " << to_string(runner->state()));
    }
  }

  std::vector<std::string> log_since(std::size_t n) const {
    return {devices.log.begin() + static_cast<std::ptrdiff_t>(n), devices.log.end()};
  }

  config::PlanConfig plan;
  ManualClock clock;
  boost::asio::io_context io;  // never run: the timer's Ticks are fired by hand
  test::ScriptedDevices devices;
  std::optional<sequencer::FieldRunner> runner;
  Clock::time_point t0;
  std::uint64_t next_frame_id = 1;
  std::size_t lockin_step = 0;
  int completions = 0;
  std::optional<sequencer::FieldResult> result;
  std::optional<Fault> fault;
};

// Every state that waits for a device, in the order one field passes them.
const std::vector<FieldState> kWaitingStates = {S::Move,      S::BackgroundBlank, S::BackgroundGrab, S::PointProject,
                                                S::PointGrab, S::PointBlank,      S::StreamOn,       S::LampsOn,
                                                S::LampsOff,  S::StreamOff,       S::Persist};

}  // namespace

TEST_CASE("Field table: a field passes every state in order and ends persisted", "[field][table]") {
  Table t;
  t.start();
  std::vector<FieldState> seen;
  for (int guard = 0; guard < 100 && t.runner->running(); ++guard) {
    if (seen.empty() || seen.back() != t.runner->state()) seen.push_back(t.runner->state());
    t.advance();
  }
  REQUIRE_FALSE(t.runner->running());
  const std::vector<FieldState> expected = {
      S::Move,       S::BackgroundBlank, S::BackgroundGrab, S::PointProject, S::PointGrab, S::PointBlank,
      S::PointProject, S::PointGrab,    S::PointBlank,     S::StreamOn,     S::LampsOn,   S::Record,
      S::LampsOff,   S::StreamOff,       S::StreamOn,       S::LampsOn,      S::Record,    S::LampsOff,
      S::StreamOff,  S::Persist};
  CHECK(seen == expected);
  CHECK(t.completions == 1);
  REQUIRE(t.result);
  CHECK(t.result->field_id == 3);
  CHECK(t.result->spots.size() == 2);
  REQUIRE(t.result->lockin.size() == 2);
  CHECK(t.result->lockin[0].result.valid);
  CHECK(t.result->lockin[1].result.valid);
  CHECK(t.devices.recorder.persisted_field == 3);
  // Per frequency the lamps go off before the stream stops.
  const auto& log = t.devices.log;
  const auto off = std::find(log.begin(), log.end(), "lamps.off");
  const auto stop = std::find(log.begin(), log.end(), "camera.stop_stream");
  CHECK(off < stop);
}

TEST_CASE("Field table: the robot method moves straight to the lock-in", "[field][table]") {
  config::PlanConfig plan = two_point_plan();
  plan.pose_method = config::PoseMethod::Robot;
  Table t(plan);
  t.start();
  t.advance();  // in position
  CHECK(t.runner->state() == S::StreamOn);
}

TEST_CASE("Field table: a failure in any state runs the cleanup, lamps off before anything else", "[field][table]") {
  for (const FieldState state : kWaitingStates) {
    DYNAMIC_SECTION("failure in " << to_string(state)) {
      Table t;
      t.start();
      t.advance_to(state);
      const std::size_t before = t.devices.log.size();
      // The stream counts as running from StreamOn's request until StreamOff confirms.
      const bool streaming = state == S::StreamOn || state == S::LampsOn || state == S::LampsOff || state == S::StreamOff;
      const Fault f{FaultSource::Camera, FaultStatus::DeviceFault, "scripted"};
      t.fail_current(f);
      CHECK(t.runner->state() == S::CleanupLamps);
      REQUIRE(t.devices.log.size() == before + 1);
      CHECK(t.devices.log[before] == "lamps.off");
      t.advance();  // lamps confirmed off
      if (streaming) {
        CHECK(t.runner->state() == S::CleanupStream);
        t.advance();
      }
      CHECK(t.runner->state() == S::CleanupProjector);
      CHECK(t.devices.log.back() == "projector.blank");
      CHECK(t.completions == 0);  // the field ends only after its cleanup
      t.advance();
      CHECK_FALSE(t.runner->running());
      CHECK(t.completions == 1);
      REQUIRE(t.fault);
      CHECK(t.fault->source == FaultSource::Camera);
      CHECK(t.fault->status == FaultStatus::DeviceFault);
    }
  }
}

TEST_CASE("Field table: an abort in any state runs the same cleanup and ends with its reason", "[field][table]") {
  for (const FieldState state : kWaitingStates) {
    DYNAMIC_SECTION("abort in " << to_string(state)) {
      Table t;
      t.start();
      t.advance_to(state);
      const std::size_t before = t.devices.log.size();
      t.runner->abort(Fault{FaultSource::Operator, FaultStatus::Cancelled, "aborted by command"});
      REQUIRE(t.devices.log.size() > before);
      CHECK(t.devices.log[before] == "lamps.off");
      // The abandoned operation completes late: the machine is not moved by it.
      const FieldState cleaning = t.runner->state();
      switch (state) {
        case S::Move: t.devices.robot.moved.complete(); break;
        case S::Persist: t.devices.recorder.persisted.complete(); break;
        default: break;
      }
      CHECK(t.runner->state() == cleaning);
      while (t.runner->running()) t.advance();
      REQUIRE(t.fault);
      CHECK(t.fault->source == FaultSource::Operator);
      CHECK(t.completions == 1);
    }
  }
}

TEST_CASE("Field table: the cleanup goes on when a device fails to confirm", "[field][table]") {
  Table t;
  t.start();
  t.advance_to(S::LampsOn);
  t.fail_current(Fault{FaultSource::Lamps, FaultStatus::DeviceFault, "over-temperature"});
  REQUIRE(t.runner->state() == S::CleanupLamps);
  t.devices.lamps.offed.fail(Fault{FaultSource::Lamps, FaultStatus::Timeout, "no read-back"});
  CHECK(t.runner->state() == S::CleanupStream);
  t.devices.camera.stopped.fail(Fault{FaultSource::Camera, FaultStatus::Disconnected, "gone"});
  CHECK(t.runner->state() == S::CleanupProjector);
  t.devices.projector.answered.fail(Fault{FaultSource::Projector, FaultStatus::Timeout, "silent"});
  CHECK_FALSE(t.runner->running());
  REQUIRE(t.fault);
  CHECK(t.fault->source == FaultSource::Lamps);  // the first fault, not the cleanup's
}

TEST_CASE("Field table: a lost frame voids the measurement, the devices are not at fault", "[field][table]") {
  Table t;
  t.start();
  t.advance_to(S::Record);
  t.devices.camera.sink->on_frame_lost(5, 6);
  t.runner->tick();
  CHECK(t.runner->state() == S::CleanupLamps);
  while (t.runner->running()) t.advance();
  REQUIRE(t.fault);
  CHECK(t.fault->status == FaultStatus::MeasurementVoid);
  CHECK(t.fault->source == FaultSource::Camera);
}

TEST_CASE("Field table: a lamp start acknowledged too late voids the run, lamps off first", "[field][table]") {
  Table t;
  t.start();
  t.advance_to(S::LampsOn);
  const std::size_t before = t.devices.log.size();
  // The plan's first run is at 0.5 Hz: 100 ms of uncertainty is 314 mrad, above the 150 mrad limit.
  t.devices.lamps.started.complete(drivers::ExcitationStarted{t.clock.now(), std::chrono::milliseconds(100)});
  CHECK(t.runner->state() == S::CleanupLamps);
  while (t.runner->running()) t.advance();
  REQUIRE(t.fault);
  CHECK(t.fault->status == FaultStatus::MeasurementVoid);
  CHECK(t.fault->source == FaultSource::Lamps);
  CHECK_THAT(t.fault->detail, Catch::Contains("uncertain by 314 mrad"));
  const auto log = t.log_since(before);
  REQUIRE_FALSE(log.empty());
  CHECK(log.front() == "lamps.off");
}

TEST_CASE("Field table: a lamp start acknowledged within the limit goes on to the record", "[field][table]") {
  Table t;
  t.start();
  t.advance_to(S::LampsOn);
  t.devices.lamps.started.complete(drivers::ExcitationStarted{t.clock.now(), std::chrono::milliseconds(40)});  // 126 mrad
  CHECK(t.runner->state() == S::Record);
}

TEST_CASE("Field table: the robot creeping during the lock-in fails the stillness check", "[field][table]") {
  Table t;
  t.start();
  t.advance_to(S::StreamOff);
  t.devices.robot.creep_mm = 0.4;
  t.advance();  // stream off: the check runs and fails
  CHECK(t.runner->state() == S::CleanupLamps);
  while (t.runner->running()) t.advance();
  REQUIRE(t.fault);
  CHECK(t.fault->source == FaultSource::Robot);
  CHECK(t.fault->status == FaultStatus::MeasurementVoid);  // measured again, not a device fault
}

TEST_CASE("Field table: a state that outlives its deadline ends in the cleanup on the next Tick", "[field][table]") {
  Table t;
  t.start();
  t.advance_to(S::PointGrab);
  t.runner->tick();
  CHECK(t.runner->state() == S::PointGrab);  // within its time
  t.clock.advance(31s);
  t.runner->tick();
  CHECK(t.runner->state() == S::CleanupLamps);
  while (t.runner->running()) t.advance();
  REQUIRE(t.fault);
  CHECK(t.fault->status == FaultStatus::Timeout);
  CHECK(t.fault->source == FaultSource::Camera);
}

TEST_CASE("Field table: the lock-in window has the deadline of its periods plus the margin", "[field][table]") {
  Table t;
  t.start();
  t.advance_to(S::Record);
  t.clock.advance(33s);  // 4 s of window + 30 s of margin not yet passed
  t.runner->tick();
  CHECK(t.runner->state() == S::Record);
  t.clock.advance(2s);
  t.runner->tick();
  CHECK(t.runner->state() == S::CleanupLamps);
}

TEST_CASE("Field table: a second field is refused while one runs, the next may start from the completion", "[field][table]") {
  Table t;
  t.start();
  std::optional<Fault> refused;
  t.runner->run(t.plan, t.plan.fields[0], t.devices.recorder, [&](drivers::Result<sequencer::FieldResult> r) {
    if (!r.ok()) refused = r.error();
  });
  REQUIRE(refused);
  CHECK(refused->status == FaultStatus::InvalidState);
  CHECK(t.runner->state() == S::Move);

  // The sequencer starts the next field from the completion of the last one.
  Table u;
  bool second_started = false;
  u.runner->run(u.plan, u.plan.fields[0], u.devices.recorder, [&](drivers::Result<sequencer::FieldResult> r) {
    REQUIRE(r.ok());
    u.runner->run(u.plan, u.plan.fields[0], u.devices.recorder, [](drivers::Result<sequencer::FieldResult>) {});
    second_started = true;
  });
  for (int guard = 0; guard < 100 && !second_started; ++guard) u.advance();
  REQUIRE(second_started);
  CHECK(u.runner->state() == S::Move);
}

// The table is its own diagram: docs/ARCHITECTURE.md shows FieldRunner::table_diagram()
// as it is, so a row added or changed without the picture fails here.
TEST_CASE("Field table: the diagram in docs/ARCHITECTURE.md is the table's own", "[field][table]") {
  std::ifstream in(test::source_dir() / "docs/ARCHITECTURE.md");
  const std::string doc((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string marker = "<!-- the field table: FieldRunner::table_diagram() -->\n```mermaid\n";
  const auto begin = doc.find(marker);
  REQUIRE(begin != std::string::npos);
  const auto from = begin + marker.size();
  const auto end = doc.find("```", from);
  REQUIRE(end != std::string::npos);
  const std::string diagram = sequencer::FieldRunner::table_diagram();
  INFO("the table's diagram:\n" << diagram);
  CHECK(doc.substr(from, end - from) == diagram);
  // Every state but Idle appears in it.
  for (int s = 1; s <= static_cast<int>(sequencer::FieldState::CleanupProjector); ++s) {
    CHECK_THAT(diagram, Catch::Contains(std::string(to_string(static_cast<sequencer::FieldState>(s))) + " "));
  }
}
