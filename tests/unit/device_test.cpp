#include <catch2/catch.hpp>

#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "drivers/device.hpp"
#include "drivers/plc_link.hpp"
#include "protocols/packml.hpp"

using namespace thermocell;
using namespace thermocell::drivers;

namespace {

// Every enumerator has its own name, none falls through to "unknown".
template <class E>
void check_names(E first, E last) {
  std::set<std::string> seen;
  for (int v = static_cast<int>(first); v <= static_cast<int>(last); ++v) {
    const std::string name(to_string(static_cast<E>(v)));
    CHECK(name != "unknown");
    CHECK(seen.insert(name).second);
  }
}

}  // namespace

TEST_CASE("Status and state enums each have a distinct name", "[drivers]") {
  check_names(FaultStatus::Ok, FaultStatus::MeasurementVoid);
  check_names(FaultSource::Robot, FaultSource::Operator);
  check_names(LifecycleState::Unconfigured, LifecycleState::Error);
  check_names(plc::CommandResult::None, plc::CommandResult::Unknown);
  check_names(plc::JobResult::None, plc::JobResult::Aborted);
  check_names(plc::UnitMode::None, plc::UnitMode::Manual);
  check_names(PackMlState::Undefined, PackMlState::Complete);
  check_names(PackMlCommand::None, PackMlCommand::Clear);
  CHECK(to_string(static_cast<FaultStatus>(99)) == "unknown");
}

TEST_CASE("PackML state numbers are those of ISA-TR88 StateCurrent", "[drivers][packml]") {
  CHECK(static_cast<int>(PackMlState::Stopped) == 2);
  CHECK(static_cast<int>(PackMlState::Idle) == 4);
  CHECK(static_cast<int>(PackMlState::Execute) == 6);
  CHECK(static_cast<int>(PackMlState::Aborted) == 9);
  CHECK(static_cast<int>(PackMlState::Held) == 11);
  CHECK(static_cast<int>(PackMlState::Complete) == 17);
}

TEST_CASE("Result carries a value or a Fault, never both", "[drivers]") {
  const Result<int> good(42);
  CHECK(good.ok());
  CHECK(good.value() == 42);
  const Result<int> bad(Fault{FaultSource::Lamps, FaultStatus::Timeout, "no reply to read of register 100 in 200 ms"});
  CHECK_FALSE(bad.ok());
  CHECK(bad.error().status == FaultStatus::Timeout);
  CHECK(bad.error().to_string() == "lamps: timeout: no reply to read of register 100 in 200 ms");
  CHECK_THROWS_AS(bad.value(), FaultException);
  CHECK_THROWS_WITH(bad.value(), "lamps: timeout: no reply to read of register 100 in 200 ms");
}

namespace {

// A device whose steps answer what the test says, and write down that they ran.
struct Steps final : Device {
  std::string_view name() const override { return "steps"; }
  std::vector<std::string> ran;
  std::optional<Fault> fail_next;
  void fault(const Fault& f, bool only_if_active) { raise_fault(f, only_if_active ? Notify::IfActive : Notify::Always); }
  void back() { recovered(); }

 protected:
  void answer(const char* step, Completion<> done) {
    ran.emplace_back(step);
    if (fail_next) {
      done(*std::exchange(fail_next, std::nullopt));
    } else {
      done(Done{});
    }
  }
  void on_configure(Deadline, Completion<> d) override { answer("configure", std::move(d)); }
  void on_activate(Deadline, Completion<> d) override { answer("activate", std::move(d)); }
  void on_deactivate(Deadline, Completion<> d) override { answer("deactivate", std::move(d)); }
  void on_make_safe(Deadline, Completion<> d) override { answer("make_safe", std::move(d)); }
};

Result<> call(Steps& d, void (Device::*op)(Deadline, Completion<>)) {
  std::optional<Result<>> r;
  (d.*op)(Deadline{}, [&](Result<> x) { r = std::move(x); });
  REQUIRE(r.has_value());
  return *r;
}

const Fault kLost{FaultSource::Projector, FaultStatus::Disconnected, "link lost"};

}  // namespace

TEST_CASE("Lifecycle: the transitions are the base's, from the steps' results", "[drivers][lifecycle]") {
  Steps d;
  std::vector<Fault> heard;
  d.set_fault_handler([&](const Fault& f) { heard.push_back(f); });
  CHECK(d.state() == LifecycleState::Unconfigured);

  const Result<> early = call(d, &Device::activate);
  REQUIRE_FALSE(early.ok());
  CHECK(early.error().status == FaultStatus::InvalidState);
  CHECK(d.ran.empty());  // refused before the driver is asked

  d.fail_next = kLost;
  CHECK_FALSE(call(d, &Device::configure).ok());
  CHECK(d.state() == LifecycleState::Error);
  REQUIRE(call(d, &Device::configure).ok());
  CHECK(d.state() == LifecycleState::Inactive);

  d.fail_next = kLost;
  CHECK_FALSE(call(d, &Device::activate).ok());
  CHECK(d.state() == LifecycleState::Inactive);
  REQUIRE(call(d, &Device::activate).ok());
  CHECK(d.state() == LifecycleState::Active);

  // Making safe leaves work whatever the step answered.
  d.fail_next = kLost;
  CHECK_FALSE(call(d, &Device::make_safe).ok());
  CHECK(d.state() == LifecycleState::Inactive);

  // A Reset of an active device deactivates it first.
  REQUIRE(call(d, &Device::activate).ok());
  d.ran.clear();
  REQUIRE(call(d, &Device::configure).ok());
  CHECK(d.ran == std::vector<std::string>{"deactivate", "configure"});
  CHECK(d.state() == LifecycleState::Inactive);
  CHECK(heard.empty());
}

TEST_CASE("Lifecycle: a fault the device raises makes it Error, and the handler hears it as asked", "[drivers][lifecycle]") {
  Steps d;
  std::vector<Fault> heard;
  d.set_fault_handler([&](const Fault& f) { heard.push_back(f); });
  d.fault(kLost, false);
  CHECK(d.state() == LifecycleState::Unconfigured);  // nothing was configured to fail
  CHECK(heard.empty());

  REQUIRE(call(d, &Device::configure).ok());
  d.fault(kLost, true);
  CHECK(d.state() == LifecycleState::Error);
  CHECK(heard.empty());  // idle: the next Reset finds it
  d.back();
  CHECK(d.state() == LifecycleState::Inactive);

  REQUIRE(call(d, &Device::activate).ok());
  d.fault(kLost, true);
  CHECK(d.state() == LifecycleState::Error);
  REQUIRE(heard.size() == 1);
  CHECK(heard[0].source == FaultSource::Projector);
  CHECK(heard[0].status == FaultStatus::Disconnected);
}
