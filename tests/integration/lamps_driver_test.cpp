#include <catch2/catch.hpp>

#include <modbus.h>

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/post.hpp>

#include <Eigen/Dense>
#include <cmath>
#include <atomic>
#include <future>
#include <memory>
#include <numbers>
#include <optional>
#include <thread>

#include "config/load.hpp"
#include "drivers/lamps/modbus_lamps.hpp"
#include "sim/lamps/lamp_simulator.hpp"
#include "tests/support/event_loop.hpp"
#include "tests/support/eventually.hpp"
#include "tests/support/temp_dir.hpp"

using namespace std::chrono_literals;
using namespace thermocell;

namespace {

using Loop = test::EventLoop;

config::LampsConfig lamps_config(const char* map_file, std::uint16_t port, double rate_hz = 50) {
  config::LampsConfig c;
  c.mode = config::DeviceMode::Simulated;
  c.endpoint = {"127.0.0.1", port};
  c.register_map_file = test::source_dir() / "config/lamps" / map_file;
  c.register_map = config::load_lamp_registers(c.register_map_file);
  c.profile = c.register_map.profile == LampRegisterMap::Profile::Generator ? config::LampsConfig::Profile::Generator
                                                                             : config::LampsConfig::Profile::Setpoint;
  c.response_timeout_ms = 200;
  c.watchdog_ms = 300;
  c.setpoint_rate_hz = rate_hz;
  return c;
}

Clock::time_point soon(const Clock& clock, std::chrono::milliseconds ms = 2000ms) { return clock.now() + ms; }

// Phase of the recorded radiated power at f relative to t0, by least squares over [from, to].
double fitted_delay_s(const sim::LampSimulator& lamps, Clock::time_point t0, double f, double from_s, double to_s,
                      double* amplitude) {
  Eigen::Matrix3d g = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (double t = from_s; t < to_s; t += 0.0005) {
    const auto at = t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(t));
    const Eigen::Vector3d x(1, std::cos(2 * std::numbers::pi * f * t), std::sin(2 * std::numbers::pi * f * t));
    g += x * x.transpose();
    b += x * lamps.radiated_pct_at(at);
  }
  const Eigen::Vector3d beta = g.ldlt().solve(b);
  *amplitude = std::hypot(beta(1), beta(2));
  return std::atan2(beta(2), beta(1)) / (2 * std::numbers::pi * f);
}

// A simulated device and a driver connected to it and activated.
struct ActiveLamps {
  ActiveLamps(const SteadyClock& clock, const char* map_file, double rate_hz = 50, double max_on_time_s = 1800)
      : map(lamps_config(map_file, 0).register_map),
        device(map, "127.0.0.1", 0, clock, {0.0, std::chrono::milliseconds(1)}) {
    device.start();
    config::LampsConfig c = lamps_config(map_file, device.port(), rate_hz);
    c.max_on_time_s = max_on_time_s;
    lamps.emplace(loop.io(), c, clock);
    REQUIRE(loop.call<drivers::Done>([&](auto done) { lamps->configure(soon(clock), done); }).ok());
    REQUIRE(loop.call<drivers::Done>([&](auto done) { lamps->activate(soon(clock), done); }).ok());
  }
  drivers::Result<drivers::ExcitationStarted> start(const drivers::ExcitationCommand& command, const Clock& clock) {
    return loop.call<drivers::ExcitationStarted>([&](auto done) { lamps->start(command, soon(clock), done); });
  }
  ~ActiveLamps() { loop.stop(); }
  LampRegisterMap map;
  sim::LampSimulator device;
  Loop loop;
  std::optional<drivers::ModbusLamps> lamps;
};

}  // namespace

TEST_CASE("Lamp driver: configure switches off what a previous run left on", "[drivers][lamps]") {
  const SteadyClock clock;
  const auto config = lamps_config("thyristor-setpoint.yaml", 0);
  sim::LampSimulator device(config.register_map, "127.0.0.1", 0, clock, {0.0, 1ms});
  device.start();
  {
    // The crashed daemon's last setpoint, written by a plain client.
    modbus_t* left = modbus_new_tcp("127.0.0.1", device.port());
    REQUIRE(modbus_connect(left) == 0);
    REQUIRE(modbus_write_register(left, config.register_map.power_setpoint.address, 3000) == 1);
    modbus_close(left);
    modbus_free(left);
  }
  std::this_thread::sleep_for(20ms);
  REQUIRE(device.commanded_pct() > 70);
  Loop loop;
  drivers::ModbusLamps lamps(loop.io(), lamps_config("thyristor-setpoint.yaml", device.port()), clock);
  const auto configured = loop.call<drivers::Done>([&](auto done) { lamps.configure(soon(clock), done); });
  REQUIRE(configured.ok());
  CHECK(device.commanded_pct() == 0);
  CHECK(lamps.state() == drivers::LifecycleState::Inactive);
  loop.stop();
}

TEST_CASE("Lamp driver: a full sine run follows the phase reference within 1 ms", "[drivers][lamps]") {
  const SteadyClock clock;
  ActiveLamps cell(clock, "thyristor-setpoint.yaml", 50);
  const auto started = cell.start({1.0, 20, 50, 60s}, clock);
  REQUIRE(started.ok());
  const Clock::time_point t0 = started.value().phase_reference;
  std::this_thread::sleep_for(3200ms);
  const auto off = cell.loop.call<drivers::LampReadback>([&](auto done) { cell.lamps->off(soon(clock), done); });
  REQUIRE(off.ok());
  sim::LampSimulator& device = cell.device;
  drivers::ModbusLamps& lamps = *cell.lamps;
  CHECK(device.commanded_pct() == 0);
  // 50 setpoints per period, each the value of its interval's middle: the held
  // sine's fundamental has the phase of the reference and sinc(pi / 50) of the amplitude.
  double amplitude = 0;
  const double delay = fitted_delay_s(device, t0, 1.0, 0.5, 3.0, &amplitude);
  INFO("delay " << delay * 1e3 << " ms, amplitude " << amplitude);
  CHECK(std::abs(delay) < 0.001);
  CHECK(amplitude == Approx(20 * std::sin(std::numbers::pi / 50) / (std::numbers::pi / 50)).epsilon(0.01));
  CHECK(lamps.setpoints_sent() >= 150);
}

TEST_CASE("Lamp driver, generator profile: the phase reference is when the device started", "[drivers][lamps]") {
  const SteadyClock clock;
  ActiveLamps cell(clock, "sine-generator.yaml");
  const auto started = cell.start({0.5, 20, 50, 60s}, clock);
  REQUIRE(started.ok());
  // The simulator stamps the start with the time it took the request, before its
  // reply, but notes it after the reply has gone: the test may ask in between.
  REQUIRE(test::eventually([&] { return cell.device.generator_started_at().has_value(); }, 1000ms));
  CHECK(std::abs(to_seconds(started.value().phase_reference - *cell.device.generator_started_at())) < 0.001);
  REQUIRE(cell.loop.call<drivers::LampReadback>([&](auto done) { cell.lamps->off(soon(clock), done); }).ok());
  std::this_thread::sleep_for(20ms);
  CHECK(cell.device.commanded_pct() == 0);
}

TEST_CASE("Lamp driver: the device's watchdog trips when the driver falls silent", "[drivers][lamps]") {
  const SteadyClock clock;
  const auto base = lamps_config("thyristor-setpoint.yaml", 0);
  sim::LampSimulator device(base.register_map, "127.0.0.1", 0, clock, {0.0, 1ms});
  device.start();
  {
    Loop loop;
    drivers::ModbusLamps lamps(loop.io(), lamps_config("thyristor-setpoint.yaml", device.port()), clock);
    REQUIRE(loop.call<drivers::Done>([&](auto done) { lamps.configure(soon(clock), done); }).ok());
    REQUIRE(loop.call<drivers::Done>([&](auto done) { lamps.activate(soon(clock), done); }).ok());
    drivers::ExcitationCommand command{0.5, 20, 50, 60s};
    REQUIRE(loop.call<drivers::ExcitationStarted>([&](auto done) { lamps.start(command, soon(clock), done); }).ok());
    std::this_thread::sleep_for(200ms);
    CHECK(device.commanded_pct() > 20);
    // The daemon dies here: no off, no more telegrams.
    loop.stop();
  }
  std::this_thread::sleep_for(500ms);  // watchdog 300 ms
  CHECK(device.watchdog_trips() == 1);
  CHECK(device.commanded_pct() == 0);
}

TEST_CASE("Lamp driver: over-temperature and a dropped link reach the fault handler", "[drivers][lamps]") {
  const SteadyClock clock;
  const auto base = lamps_config("thyristor-setpoint.yaml", 0);
  auto device = std::make_unique<sim::LampSimulator>(base.register_map, "127.0.0.1", 0, clock, sim::LampSimulatorOptions{0.0, 1ms});
  device->start();
  Loop loop;
  drivers::ModbusLamps lamps(loop.io(), lamps_config("thyristor-setpoint.yaml", device->port()), clock);
  std::promise<Fault> first_fault;
  bool reported = false;
  lamps.set_fault_handler([&](const Fault& e) {
    if (!reported) first_fault.set_value(e);
    reported = true;
  });
  REQUIRE(loop.call<drivers::Done>([&](auto done) { lamps.configure(soon(clock), done); }).ok());
  REQUIRE(loop.call<drivers::Done>([&](auto done) { lamps.activate(soon(clock), done); }).ok());
  SECTION("over-temperature") {
    device->set_over_temperature(true);
    auto fault = first_fault.get_future();
    REQUIRE(fault.wait_for(2s) == std::future_status::ready);
    const auto e = fault.get();
    CHECK(e.status == FaultStatus::DeviceFault);
    CHECK(e.detail == "the device reports over-temperature");
  }
  SECTION("the device vanishes") {
    drivers::ExcitationCommand command{0.5, 20, 50, 60s};
    REQUIRE(loop.call<drivers::ExcitationStarted>([&](auto done) { lamps.start(command, soon(clock), done); }).ok());
    device.reset();  // the connection is killed
    auto fault = first_fault.get_future();
    REQUIRE(fault.wait_for(2s) == std::future_status::ready);
    const auto e = fault.get();
    CHECK((e.status == FaultStatus::Disconnected || e.status == FaultStatus::Timeout));
    CHECK(lamps.state() == drivers::LifecycleState::Error);
  }
  loop.stop();
}

TEST_CASE("Lamp driver: a Modbus exception becomes a typed error naming it", "[drivers][lamps]") {
  const SteadyClock clock;
  // The device serves the setpoint map; the driver is configured with registers it does not have.
  const auto served = lamps_config("thyristor-setpoint.yaml", 0);
  sim::LampSimulator device(served.register_map, "127.0.0.1", 0, clock);
  device.start();
  auto wrong = lamps_config("thyristor-setpoint.yaml", device.port());
  wrong.register_map.power_setpoint.address = 40;
  Loop loop;
  drivers::ModbusLamps lamps(loop.io(), wrong, clock);
  const auto r = loop.call<drivers::Done>([&](auto done) { lamps.configure(soon(clock), done); });
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().status == FaultStatus::ProtocolError);
  CHECK(r.error().detail == "the device answered function 16 with Modbus exception 2 (illegal data address)");
  loop.stop();
}

TEST_CASE("Lamp driver: a device that stops answering times out, and a new link works at once", "[drivers][lamps]") {
  const SteadyClock clock;
  ActiveLamps cell(clock, "sine-generator.yaml");
  cell.device.set_link_fault(sim::LinkFault::Silent);
  const auto silent = cell.loop.call<drivers::LampReadback>([&](auto done) { cell.lamps->off(soon(clock), done); });
  REQUIRE_FALSE(silent.ok());
  CHECK(silent.error().status == FaultStatus::Timeout);

  // The Reset after it opens a new link while a request of the old one is still
  // in flight: that request ends, and nothing of the old link holds the new one's
  // queue. (A request left in flight with its timer re-armed hung the Reset after
  // lamps_silent in the end-to-end fault matrix.)
  std::promise<drivers::Result<drivers::LampReadback>> stale;
  cell.loop.run([&] { cell.lamps->off(soon(clock), [&](auto r) { stale.set_value(std::move(r)); }); });
  // Long enough for the device to swallow the request, well inside the driver's
  // 200 ms response timeout.
  std::this_thread::sleep_for(50ms);
  cell.device.set_link_fault(sim::LinkFault::None);
  auto reopened = std::async(std::launch::async, [&] {
    return cell.loop.call<drivers::Done>([&](auto done) { cell.lamps->configure(soon(clock), done); });
  });
  REQUIRE(reopened.wait_for(5s) == std::future_status::ready);
  const auto r = reopened.get();
  INFO((r.ok() ? std::string("ok") : r.error().to_string()));
  CHECK(r.ok());
  auto old_request = stale.get_future();
  REQUIRE(old_request.wait_for(1s) == std::future_status::ready);
  CHECK_FALSE(old_request.get().ok());
}

TEST_CASE("Lamp driver: a device answering every request with an exception is a typed error", "[drivers][lamps]") {
  const SteadyClock clock;
  ActiveLamps cell(clock, "sine-generator.yaml");
  cell.device.set_link_fault(sim::LinkFault::Garbage);
  const auto r = cell.loop.call<drivers::LampReadback>([&](auto done) { cell.lamps->off(soon(clock), done); });
  REQUIRE_FALSE(r.ok());
  CHECK_THAT(r.error().detail, Catch::Contains("Modbus exception 4"));
}

TEST_CASE("Lamp driver: no device at the address is a clear connection error", "[drivers][lamps]") {
  const SteadyClock clock;
  Loop loop;
  // A loopback port with nothing listening (the simulator's, after it stopped).
  std::uint16_t port = 0;
  {
    const auto base = lamps_config("thyristor-setpoint.yaml", 0);
    sim::LampSimulator gone(base.register_map, "127.0.0.1", 0, clock);
    gone.start();
    port = gone.port();
  }
  drivers::ModbusLamps lamps(loop.io(), lamps_config("thyristor-setpoint.yaml", port), clock);
  const auto r = loop.call<drivers::Done>([&](auto done) { lamps.configure(soon(clock), done); });
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().status == FaultStatus::Disconnected);
  CHECK_THAT(r.error().detail, Catch::StartsWith("cannot connect to 127.0.0.1:" + std::to_string(port)));
  loop.stop();
}

TEST_CASE("Lamp driver: the maximum on-time ends a run by itself", "[drivers][lamps]") {
  const SteadyClock clock;
  ActiveLamps cell(clock, "thyristor-setpoint.yaml");
  std::promise<Fault> fault;
  cell.lamps->set_fault_handler([&](const Fault& e) { fault.set_value(e); });
  REQUIRE(cell.start({0.5, 20, 50, 300ms}, clock).ok());
  auto reported = fault.get_future();
  REQUIRE(reported.wait_for(2s) == std::future_status::ready);
  CHECK(reported.get().detail == "the maximum on-time of the run was reached");
  std::this_thread::sleep_for(50ms);
  CHECK(cell.device.commanded_pct() == 0);
}

TEST_CASE("Lamp driver, generator profile: the maximum on-time ends a run at the device too", "[drivers][lamps]") {
  const SteadyClock clock;
  ActiveLamps cell(clock, "sine-generator.yaml");
  std::promise<Fault> fault;
  cell.lamps->set_fault_handler([&](const Fault& e) { fault.set_value(e); });
  REQUIRE(cell.start({0.5, 20, 50, 300ms}, clock).ok());
  REQUIRE(cell.device.generator_started_at().has_value());
  auto reported = fault.get_future();
  REQUIRE(reported.wait_for(2s) == std::future_status::ready);
  CHECK(reported.get().detail == "the maximum on-time of the run was reached");
  // Read at the device: power off, generator stopped.
  REQUIRE(test::eventually([&] { return cell.device.commanded_pct() == 0 && cell.device.radiated_pct() < 0.5; }));
}

TEST_CASE("Lamp driver, generator profile: the device's own maximum on-time holds when the daemon's timer does not run", "[drivers][lamps]") {
  const SteadyClock clock;
  const auto base = lamps_config("sine-generator.yaml", 0);
  REQUIRE(base.register_map.max_on_time_s.has_value());
  sim::LampSimulator device(base.register_map, "127.0.0.1", 0, clock, {0.0, 1ms});
  device.start();
  config::LampsConfig c = lamps_config("sine-generator.yaml", device.port());
  c.max_on_time_s = 1;
  {
    Loop loop;
    drivers::ModbusLamps lamps(loop.io(), c, clock);
    REQUIRE(loop.call<drivers::Done>([&](auto done) { lamps.configure(soon(clock), done); }).ok());
    REQUIRE(loop.call<drivers::Done>([&](auto done) { lamps.activate(soon(clock), done); }).ok());
    REQUIRE(loop.call<drivers::ExcitationStarted>([&](auto done) { lamps.start({0.5, 20, 50, 60s}, soon(clock), done); }).ok());
    // The daemon hangs here: its timers stop, no off is sent.
    loop.stop();
  }
  // Another client keeps the device's communication watchdog fed, as a hung
  // daemon's keep-alive might; only the device's own limit switches off.
  modbus_t* other = modbus_new_tcp("127.0.0.1", device.port());
  REQUIRE(modbus_connect(other) == 0);
  std::uint16_t limit = 0;
  REQUIRE(modbus_read_registers(other, base.register_map.max_on_time_s->address, 1, &limit) == 1);
  CHECK(limit == 1);  // written by the driver at activation
  CHECK(device.commanded_pct() > 20);
  const auto until = std::chrono::steady_clock::now() + 1500ms;
  std::uint16_t word = 0;
  while (std::chrono::steady_clock::now() < until) {
    modbus_read_registers(other, 1, 1, &word);
    std::this_thread::sleep_for(100ms);
  }
  modbus_close(other);
  modbus_free(other);
  CHECK(device.max_on_trips() == 1);
  CHECK(device.watchdog_trips() == 0);
  CHECK(device.commanded_pct() == 0);
}

// The first fault a driver reports, however many follow. The handler owns what it
// sets: the driver may report again after this is gone, until its loop stops.
class FirstFault {
 public:
  explicit FirstFault(drivers::ModbusLamps& lamps) {
    lamps.set_fault_handler([state = state_](const Fault& e) {
      if (!state->reported.exchange(true)) state->promise.set_value(e);
    });
  }
  std::optional<Fault> within(std::chrono::milliseconds wait) {
    auto f = state_->promise.get_future();
    if (f.wait_for(wait) != std::future_status::ready) return std::nullopt;
    return f.get();
  }

 private:
  struct State {
    std::atomic<bool> reported = false;
    std::promise<Fault> promise;
  };
  std::shared_ptr<State> state_ = std::make_shared<State>();
};

TEST_CASE("Lamp driver, generator profile: a device that stops its sine by itself during a run is a fault", "[drivers][lamps]") {
  const SteadyClock clock;
  ActiveLamps cell(clock, "sine-generator.yaml");
  FirstFault first(*cell.lamps);
  REQUIRE(cell.start({0.5, 20, 50, 60s}, clock).ok());
  // The device's own maximum on-time set lower at the device (its panel, another
  // tool) than the daemon's: it stops the sine and reports no fault bit.
  modbus_t* other = modbus_new_tcp("127.0.0.1", cell.device.port());
  REQUIRE(modbus_connect(other) == 0);
  REQUIRE(modbus_write_register(other, cell.map.max_on_time_s->address, 1) == 1);
  modbus_close(other);
  modbus_free(other);
  const std::optional<Fault> e = first.within(3s);
  REQUIRE(e.has_value());
  CHECK(e->status == FaultStatus::DeviceFault);
  CHECK_THAT(e->detail, Catch::Contains("stopped by itself during the run"));
  CHECK(cell.device.max_on_trips() == 1);
  CHECK(cell.device.watchdog_trips() == 0);
}

// The setpoint profile meets a stall as late setpoints (kMaxLateSetpointsInARow);
// a generator runs on between telegrams, so only the silence tells.
TEST_CASE("Lamp driver, generator profile: a stalled loop that let the device's watchdog trip during a run is a fault", "[drivers][lamps]") {
  const SteadyClock clock;
  ActiveLamps cell(clock, "sine-generator.yaml");  // watchdog 300 ms
  FirstFault first(*cell.lamps);
  REQUIRE(cell.start({0.5, 20, 50, 60s}, clock).ok());
  std::this_thread::sleep_for(200ms);
  REQUIRE(cell.device.commanded_pct() > 20);
  cell.loop.run([] { std::this_thread::sleep_for(500ms); });  // the loop starved, as by a blocking call
  const std::optional<Fault> e = first.within(2s);
  REQUIRE(e.has_value());
  CHECK(e->status == FaultStatus::DeviceFault);
  CHECK_THAT(e->detail, Catch::Contains("longer than its watchdog (300 ms)"));
  CHECK(cell.device.watchdog_trips() == 1);
  // Read at the device: the driver's off followed, and the stream did not resume.
  REQUIRE(test::eventually([&] { return cell.device.commanded_pct() == 0; }));
  std::this_thread::sleep_for(100ms);
  CHECK(cell.device.commanded_pct() == 0);
}

TEST_CASE("Lamp driver: lamps.max_on_time_s caps a run that asks for longer", "[drivers][lamps]") {
  const SteadyClock clock;
  ActiveLamps cell(clock, "thyristor-setpoint.yaml", 50, 1);  // the shortest cap the key allows
  std::promise<Fault> fault;
  cell.lamps->set_fault_handler([&](const Fault& e) { fault.set_value(e); });
  REQUIRE(cell.start({0.5, 20, 50, 60s}, clock).ok());
  auto reported = fault.get_future();
  REQUIRE(reported.wait_for(4s) == std::future_status::ready);
  REQUIRE(test::eventually([&] { return cell.device.commanded_pct() == 0; }));
}

TEST_CASE("Lamp driver: it reconnects by itself after the device comes back, lamps off", "[drivers][lamps]") {
  const SteadyClock clock;
  const auto base = lamps_config("thyristor-setpoint.yaml", 0);
  auto device = std::make_unique<sim::LampSimulator>(base.register_map, "127.0.0.1", 0, clock, sim::LampSimulatorOptions{0.0, 1ms});
  device->start();
  const std::uint16_t port = device->port();
  Loop loop;
  drivers::ModbusLamps lamps(loop.io(), lamps_config("thyristor-setpoint.yaml", port), clock);
  std::atomic<int> faults{0};
  lamps.set_fault_handler([&](const Fault&) { ++faults; });
  REQUIRE(loop.call<drivers::Done>([&](auto done) { lamps.configure(soon(clock), done); }).ok());
  REQUIRE(loop.call<drivers::Done>([&](auto done) { lamps.activate(soon(clock), done); }).ok());
  device.reset();  // power cycle of the controller
  for (int i = 0; i < 200 && faults == 0; ++i) std::this_thread::sleep_for(5ms);
  REQUIRE(faults >= 1);
  device = std::make_unique<sim::LampSimulator>(base.register_map, "127.0.0.1", port, clock, sim::LampSimulatorOptions{0.0, 1ms});
  device->start();
  const auto reconnects = [&] { return loop.get([&] { return lamps.reconnects(); }); };
  for (int i = 0; i < 400 && reconnects() == 0; ++i) std::this_thread::sleep_for(10ms);
  CHECK(reconnects() == 1);
  CHECK(device->commanded_pct() == 0);
  loop.stop();
  CHECK(lamps.state() == drivers::LifecycleState::Inactive);
}

TEST_CASE("Lamp driver refuses a setpoint stream with fewer than 50 setpoints per period", "[drivers][lamps]") {
  const SteadyClock clock;
  ActiveLamps cell(clock, "thyristor-setpoint.yaml", 20);
  const auto r = cell.start({0.5, 20, 50, 60s}, clock);
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().status == FaultStatus::ConfigurationError);
  CHECK_THAT(r.error().detail, Catch::Contains("gives fewer than 50 setpoints per period"));
}
