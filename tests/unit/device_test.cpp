#include <catch2/catch.hpp>

#include <set>
#include <string>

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
