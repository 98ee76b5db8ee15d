// Making the cell safe, one event at a time with scripted devices: every device is
// commanded at once, a silent one does not hold back the others, and the journal is
// written only after all of them were commanded.
#include <catch2/catch.hpp>

#include <algorithm>

#include "sequencer/sequencer.hpp"
#include "tests/support/scripted_devices.hpp"

using namespace thermocell;
using namespace std::chrono_literals;
using S = PackMlState;

namespace {

struct Cell {
  Cell() {
    sequencer::FieldRunnerSettings s;
    s.intrinsics.width_px = 8;
    s.intrinsics.height_px = 6;
    sequencer.emplace(io, devices.devices(), s, clock);
    plan.name = "safety";
    plan.lockin = {{0.5, 1, 1, 20}};
    plan.fields = {config::FieldPlan{}};
    REQUIRE(sequencer->select(plan, devices.recorder).accepted);
    REQUIRE(sequencer->command(PackMlCommand::Reset).accepted);  // scripted devices come up at once
    REQUIRE(sequencer->status().state == S::Idle);
    devices.log.clear();
  }
  std::ptrdiff_t position(const std::string& entry) const {
    const auto it = std::find(devices.log.begin(), devices.log.end(), entry);
    return it == devices.log.end() ? -1 : it - devices.log.begin();
  }
  ManualClock clock;
  boost::asio::io_context io;  // never run
  test::ScriptedDevices devices;
  config::PlanConfig plan;
  std::optional<sequencer::Sequencer> sequencer;
};

}  // namespace

TEST_CASE("Making safe commands every device at once, a silent one holds back no other", "[sequencer][safety]") {
  Cell cell;
  cell.devices.lamps.hold_make_safe = true;  // the lamps' link is dead: no answer
  cell.sequencer->fault(Fault{FaultSource::Plc, FaultStatus::Timeout, "heartbeat"});
  CHECK(cell.sequencer->status().state == S::Aborting);
  for (const char* d : {"lamps.make_safe", "projector.make_safe", "robot.make_safe", "camera.make_safe"}) {
    INFO(d);
    CHECK(cell.position(d) >= 0);
  }
  CHECK(cell.position("lamps.make_safe") == 0);  // the lamps first
  // Written after every device was commanded, not before.
  const auto journal = cell.position("recorder.aborting");
  REQUIRE(journal >= 0);
  CHECK(journal > cell.position("camera.make_safe"));
  CHECK(cell.position("lamps.off") < 0);  // the read-back waits for every answer

  cell.devices.lamps.made_safe.complete();
  REQUIRE(cell.position("lamps.off") >= 0);
  cell.devices.lamps.offed.complete();
  CHECK(cell.sequencer->status().state == S::Aborted);
  REQUIRE(cell.sequencer->status().stop);
  CHECK(cell.sequencer->status().stop->source == FaultSource::Plc);
}

TEST_CASE("A journal that cannot be written does not stop the cell going safe", "[sequencer][safety]") {
  struct FullDisk final : sequencer::JobRecorder {
    std::set<int> completed_fields() override { return {}; }
    void event(const sequencer::JobEvent&) override { throw std::runtime_error("No space left on device"); }
    void persist(const sequencer::FieldResult&, drivers::Completion<> d) override { d(drivers::Done{}); }
    void finish(drivers::Completion<> d) override { d(drivers::Done{}); }
  } full;
  ManualClock clock;
  boost::asio::io_context io;
  test::ScriptedDevices devices;
  sequencer::FieldRunnerSettings s;
  s.intrinsics.width_px = 8;
  s.intrinsics.height_px = 6;
  sequencer::Sequencer seq(io, devices.devices(), s, clock);
  config::PlanConfig plan;
  plan.lockin = {{0.5, 1, 1, 20}};
  plan.fields = {config::FieldPlan{}};
  REQUIRE(seq.select(plan, full).accepted);
  REQUIRE(seq.command(PackMlCommand::Reset).accepted);
  seq.fault(Fault{FaultSource::Storage, FaultStatus::DeviceFault, "disk"});
  devices.lamps.offed.complete();  // the read-back after every device answered
  CHECK(seq.status().state == S::Aborted);
  CHECK(std::count(devices.log.begin(), devices.log.end(), "lamps.make_safe") == 1);
}
