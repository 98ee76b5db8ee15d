#include <catch2/catch.hpp>

#include <modbus.h>

#include <cerrno>
#include <cmath>
#include <numbers>
#include <thread>

#include "config/load.hpp"
#include "sim/lamps/lamp_simulator.hpp"
#include "tests/support/eventually.hpp"
#include "tests/support/temp_dir.hpp"

using namespace std::chrono_literals;
using namespace thermocell;

using thermocell::test::eventually;

namespace {

LampRegisterMap shipped(const char* name) {
  return config::load_lamp_registers(test::source_dir() / "config/lamps" / name);
}

// A plain libmodbus client, as independent of the simulator as the PLC's would be.
class Client {
 public:
  explicit Client(std::uint16_t port) : ctx_(modbus_new_tcp("127.0.0.1", port)) {
    REQUIRE(ctx_ != nullptr);
    modbus_set_response_timeout(ctx_, 1, 0);
    REQUIRE(modbus_connect(ctx_) == 0);
  }
  ~Client() {
    modbus_close(ctx_);
    modbus_free(ctx_);
  }
  void write(const modbus::Register& r, double value, modbus::WordOrder order) {
    const modbus::Encoded e = modbus::encode(r, value, order);
    REQUIRE(e.ok);
    REQUIRE(modbus_write_registers(ctx_, r.address, static_cast<int>(e.count), e.words.data()) == static_cast<int>(e.count));
  }
  double read(const modbus::Register& r, modbus::WordOrder order) {
    std::uint16_t words[2] = {};
    REQUIRE(modbus_read_registers(ctx_, r.address, static_cast<int>(modbus::word_count(r.type)), words) ==
            static_cast<int>(modbus::word_count(r.type)));
    return modbus::decode(r, words, order);
  }
  modbus_t* raw() { return ctx_; }

 private:
  modbus_t* ctx_;
};

// Polls until `done` or two seconds of real time pass.
// A simulator of one shipped register map, serving on loopback.
struct Served {
  Served(const char* map_file, sim::LampSimulatorOptions options)
      : map(shipped(map_file)), lamps(map, "127.0.0.1", 0, clock, options) {
    lamps.start();
  }
  const SteadyClock clock;
  const LampRegisterMap map;
  sim::LampSimulator lamps;
};

}  // namespace

TEST_CASE("Lamp simulator, setpoint profile: power follows the setpoint through the filament lag", "[sim][lamps]") {
  Served served("thyristor-setpoint.yaml", {0.05, 2ms});
  const SteadyClock& clock = served.clock;
  const LampRegisterMap& map = served.map;
  sim::LampSimulator& lamps = served.lamps;
  Client plc(lamps.port());
  plc.write(map.power_setpoint, 50, map.word_order);
  CHECK(eventually([&] { return std::abs(plc.read(map.power_actual, map.word_order) - 50) < 0.1; }));
  CHECK(lamps.commanded_pct() == Approx(50).margin(0.03));
  const auto status = static_cast<int>(plc.read(map.status, map.word_order));
  CHECK((status & (1 << map.on_bit)) != 0);
  CHECK(lamps.telegrams() >= 2);
  // Back to 0 %: the power decays through the lag; before the first step the
  // renderer's history reads 0.
  plc.write(map.power_setpoint, 0, map.word_order);
  CHECK(eventually([&] { return lamps.radiated_pct() < 0.1; }));
  CHECK(lamps.radiated_pct_at(clock.now() - 10s) == 0);
}

TEST_CASE("Lamp simulator: the watchdog cuts the power when the driver stops talking", "[sim][lamps]") {
  Served served("thyristor-setpoint.yaml", {0.02, 2ms});
  const LampRegisterMap& map = served.map;
  sim::LampSimulator& lamps = served.lamps;
  Client driver(lamps.port());
  driver.write(map.watchdog_ms, 100, map.word_order);
  driver.write(map.power_setpoint, 40, map.word_order);
  CHECK(eventually([&] { return lamps.radiated_pct() > 39; }));
  // Silence: more than 100 ms without a telegram.
  CHECK(eventually([&] { return lamps.watchdog_trips() == 1 && lamps.radiated_pct() < 0.5; }));
  CHECK(driver.read(map.power_setpoint, map.word_order) == 0);
}

TEST_CASE("Lamp simulator: over-temperature and device faults switch off and show in the status", "[sim][lamps]") {
  Served served("thyristor-setpoint.yaml", {0.02, 2ms});
  const LampRegisterMap& map = served.map;
  sim::LampSimulator& lamps = served.lamps;
  Client driver(lamps.port());
  driver.write(map.power_setpoint, 60, map.word_order);
  CHECK(eventually([&] { return lamps.radiated_pct() > 59; }));
  lamps.set_over_temperature(true);
  CHECK(eventually([&] { return lamps.radiated_pct() < 0.5; }));
  auto status = static_cast<int>(driver.read(map.status, map.word_order));
  CHECK((status & (1 << map.over_temperature_bit)) != 0);
  lamps.set_over_temperature(false);
  lamps.set_device_fault(true);
  status = static_cast<int>(driver.read(map.status, map.word_order));
  CHECK((status & (1 << map.device_fault_bit)) != 0);
  CHECK((status & (1 << map.over_temperature_bit)) == 0);
}

TEST_CASE("Lamp simulator, generator profile: the sine starts at zero phase on run", "[sim][lamps]") {
  Served served("sine-generator.yaml", {0.0, 1ms});
  const LampRegisterMap& map = served.map;
  sim::LampSimulator& lamps = served.lamps;
  Client driver(lamps.port());
  driver.write(*map.frequency_hz, 2.0, map.word_order);
  driver.write(*map.amplitude_pct, 20, map.word_order);
  driver.write(*map.offset_pct, 50, map.word_order);
  CHECK(lamps.commanded_pct() == 0);  // not running yet
  driver.write(*map.run, 1, map.word_order);
  REQUIRE(eventually([&] { return lamps.generator_started_at().has_value(); }));
  const auto t0 = *lamps.generator_started_at();
  std::this_thread::sleep_for(300ms);
  // With no lag the recorded power is the sine itself: 50 + 20 cos(2 pi 2 Hz (t - t0)).
  double worst = 0;
  for (double dt = 0.05; dt < 0.25; dt += 0.01) {
    const auto t = t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(dt));
    worst = std::max(worst, std::abs(lamps.radiated_pct_at(t) - (50 + 20 * std::cos(2 * std::numbers::pi * 2.0 * dt))));
  }
  CHECK(worst < 1.5);  // 1 ms steps of a 2 Hz, 20 % sine: at most 0.25 % between samples, plus scheduling
  driver.write(*map.run, 0, map.word_order);
  CHECK(eventually([&] { return lamps.radiated_pct() < 0.01; }));
}

TEST_CASE("Lamp simulator answers a read outside its map with an illegal-address exception", "[sim][lamps]") {
  Served served("thyristor-setpoint.yaml", {});
  sim::LampSimulator& lamps = served.lamps;
  Client driver(lamps.port());
  std::uint16_t words[4];
  CHECK(modbus_read_registers(driver.raw(), 100, 2, words) == -1);
  CHECK(errno == EMBXILADD);
}
