// tools/bench modbus: the stop path from the PLC's Stop write to 0 % lamp power at
// the simulated device (through thermocell's PLC server and lamp driver on one
// event loop, as in the daemon), and the setpoint stream's timing at the device.
#include <chrono>
#include <cmath>
#include <future>
#include <thread>

#include "config/load.hpp"
#include "drivers/lamps/modbus_lamps.hpp"
#include "drivers/plc/modbus_plc_server.hpp"
#include "sim/lamps/lamp_simulator.hpp"
#include "sim/plc/plc_simulator.hpp"
#include "tests/support/event_loop.hpp"
#include "tools/benchmarks/bench_output.hpp"

namespace thermocell::bench {
namespace {

using namespace std::chrono_literals;


}  // namespace

int run_modbus_bench(int trials, const std::string& map_file) {
  const SteadyClock clock;
  test::EventLoop loop;
  boost::asio::io_context& io = loop.io();

  config::LampsConfig lamps_config;
  lamps_config.mode = config::DeviceMode::Simulated;
  lamps_config.register_map_file = map_file;
  lamps_config.register_map = config::load_lamp_registers(map_file);
  lamps_config.setpoint_rate_hz = 50;
  lamps_config.watchdog_ms = 1000;
  sim::LampSimulator device(lamps_config.register_map, "127.0.0.1", 0, clock, {0.0, 1ms});
  device.start();
  lamps_config.endpoint = {"127.0.0.1", device.port()};
  drivers::ModbusLamps lamps(io, lamps_config, clock);

  config::PlcConfig plc_config;
  plc_config.listen = {"127.0.0.1", 0};
  plc_config.allowed_clients = {"127.0.0.1"};
  plc_config.heartbeat_timeout_ms = 60'000;
  drivers::ModbusPlcServer server(io, plc_config, clock);
  // The sequencer's part, reduced to the stop path: Stop switches the lamps off.
  server.set_command_handler([&](const drivers::PlcRequest& r) {
    if (r.command == PackMlCommand::Stop) lamps.off(clock.now() + 2s, [](drivers::Result<drivers::LampReadback>) {});
    return drivers::CommandResult::Accepted;
  });
  const auto ready = [](const drivers::Result<>& r) {
    if (!r.ok()) throw std::runtime_error(r.error().to_string());
  };
  ready(loop.call<drivers::Done>([&](auto done) { lamps.configure(clock.now() + 2s, done); }));
  ready(loop.call<drivers::Done>([&](auto done) { lamps.activate(clock.now() + 2s, done); }));
  ready(loop.call<drivers::Done>([&](auto done) { server.configure(clock.now() + 2s, done); }));
  sim::PlcSimulator plc("127.0.0.1", server.port());
  plc.connect();

  const drivers::ExcitationCommand command{0.5, 20, 50, 3600s};
  std::vector<double> latency_ms;
  for (int t = 0; t < trials; ++t) {
    if (!loop.call<drivers::ExcitationStarted>([&](auto done) { lamps.start(command, clock.now() + 2s, done); }).ok()) {
      emit("modbus", "stop latency", "error_start_failed", 1, "trials");
      break;
    }
    while (device.commanded_pct() < 1) std::this_thread::sleep_for(1ms);
    std::this_thread::sleep_for(20ms);
    const auto before = std::chrono::steady_clock::now();
    plc.command(PackMlCommand::Stop, 0ms);  // write only; the device is watched below
    while (device.commanded_pct() > 0 && std::chrono::steady_clock::now() - before < 2s) std::this_thread::yield();
    latency_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - before).count());
  }
  const std::string c = "PLC Stop write -> 0 % at the device, " + lamps_config.register_map.name;
  emit("modbus", c, "stop_latency_ms_p50", percentile(latency_ms, 50), "ms");
  emit("modbus", c, "stop_latency_ms_p99", percentile(latency_ms, 99), "ms");
  emit("modbus", c, "stop_latency_ms_max", percentile(latency_ms, 100), "ms");
  emit("modbus", c, "ratio_stop_latency_p99_vs_target_100ms", percentile(latency_ms, 99) / 100, "ratio");

  // Setpoint stream: 3 s at 50 Hz; arrival times at the device against the schedule.
  const auto started = loop.call<drivers::ExcitationStarted>([&](auto done) { lamps.start(command, clock.now() + 2s, done); });
  if (started.ok()) {
    const auto t0 = started.value().phase_reference;
    std::this_thread::sleep_for(3s);
    loop.call<drivers::LampReadback>([&](auto done) { lamps.off(clock.now() + 2s, done); });
    std::vector<double> lateness_ms, interval_ms;
    std::optional<Clock::time_point> previous;
    for (const auto& at : device.write_times()) {
      if (at < t0 || at > t0 + 2900ms) continue;
      const double since = to_seconds(at - t0) * 1e3;
      lateness_ms.push_back(since - 20.0 * std::floor(since / 20.0 + 1e-9));  // past the scheduled 20 ms slot
      if (previous) interval_ms.push_back(to_seconds(at - *previous) * 1e3);
      previous = at;
    }
    double sum = 0, sum2 = 0;
    for (double i : interval_ms) {
      sum += i;
      sum2 += i * i;
    }
    const double n = static_cast<double>(interval_ms.size());
    const std::string s = "setpoint stream 50 Hz, " + lamps_config.register_map.name;
    emit("modbus", s, "setpoints_received", static_cast<double>(lateness_ms.size()), "setpoints");
    emit("modbus", s, "interval_ms_mean", sum / n, "ms");
    emit("modbus", s, "interval_jitter_ms_rms", std::sqrt(std::max(0.0, sum2 / n - (sum / n) * (sum / n))), "ms");
    emit("modbus", s, "arrival_after_schedule_ms_p50", percentile(lateness_ms, 50), "ms");
    emit("modbus", s, "arrival_after_schedule_ms_p99", percentile(lateness_ms, 99), "ms");
  }
  loop.stop();
  return 0;
}

}  // namespace thermocell::bench
