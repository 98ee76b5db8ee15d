#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "core/clock.hpp"
#include "sim/link_fault.hpp"
#include "protocols/lamp_registers.hpp"

// A lamp power controller on loopback: a Modbus TCP server (libmodbus) with the
// register map of either profile, the halogen filament's first-order lag, the
// communication watchdog, and injectable over-temperature and device faults. The
// thermal scene renderer reads the radiated power over time in-process.
namespace thermocell::sim {

struct LampSimulatorOptions {
  double time_constant_s = 0.3;                // filament lag
  std::chrono::milliseconds step{2};           // real time between physics steps
  std::size_t history_samples = 200'000;       // radiated power kept for the renderer
};

class LampSimulator {
 public:
  // `port` 0: the system picks one; port() tells which after start().
  LampSimulator(LampRegisterMap map, std::string host, std::uint16_t port, const Clock& clock,
                LampSimulatorOptions options = {});
  ~LampSimulator();
  LampSimulator(const LampSimulator&) = delete;
  LampSimulator& operator=(const LampSimulator&) = delete;

  // Binds and serves on its own thread; throws Error naming the endpoint when it cannot bind.
  void start();
  void stop();
  std::uint16_t port() const { return bound_port_; }

  double commanded_pct() const { return commanded_.load(); }
  double radiated_pct() const { return radiated_.load(); }
  // Linear between the recorded physics steps; 0 before the first.
  double radiated_pct_at(Clock::time_point t) const;
  std::optional<Clock::time_point> generator_started_at() const;
  std::uint64_t telegrams() const { return telegrams_.load(); }
  std::uint64_t watchdog_trips() const { return watchdog_trips_.load(); }
  // Times the device's own maximum on-time switched the power off.
  std::uint64_t max_on_trips() const { return max_on_trips_.load(); }

  // Receipt times of the write requests (setpoints, commands), the latest first out.
  std::vector<Clock::time_point> write_times() const;

  void set_over_temperature(bool on) { over_temperature_ = on; }
  void set_device_fault(bool on) { device_fault_ = on; }
  // Garbage: every request is answered with Modbus exception 4 (server device failure).
  void set_link_fault(LinkFault fault) { link_fault_ = fault; }
  // A welded contactor or a firmware that acknowledges an off and keeps the power:
  // writes of 0 to the setpoint and the generator's run are answered and ignored.
  // The communication watchdog still works.
  void set_ignore_off(bool on) { ignore_off_ = on; }
  // Closes every client connection (a controller restarting); it accepts new ones.
  void drop_clients() { drop_clients_ = true; }

  // Connections served at once; more are closed on accept.
  static constexpr std::size_t kMaxClients = 8;

 private:
  void serve();
  void step(Clock::time_point now);
  void after_request(Clock::time_point now);

  LampRegisterMap map_;
  std::string host_;
  std::uint16_t requested_port_;
  std::uint16_t bound_port_ = 0;
  const Clock& clock_;
  LampSimulatorOptions options_;

  void* context_ = nullptr;  // modbus_t
  void* mapping_ = nullptr;  // modbus_mapping_t
  int listen_socket_ = -1;
  std::thread thread_;
  std::atomic<bool> running_{false};

  std::atomic<double> commanded_{0};
  std::atomic<double> radiated_{0};
  std::atomic<bool> over_temperature_{false};
  std::atomic<bool> device_fault_{false};
  std::atomic<LinkFault> link_fault_{LinkFault::None};
  std::atomic<bool> drop_clients_{false};
  std::atomic<bool> ignore_off_{false};
  std::atomic<std::uint64_t> telegrams_{0};
  std::atomic<std::uint64_t> watchdog_trips_{0};
  std::atomic<std::uint64_t> max_on_trips_{0};
  std::optional<Clock::time_point> on_since_;  // serve thread only

  // Server thread only.
  Clock::time_point last_telegram_{};
  Clock::time_point last_step_{};
  bool run_ = false;

  mutable std::mutex history_mutex_;
  std::deque<std::pair<Clock::time_point, double>> history_;
  std::deque<Clock::time_point> write_times_;
  std::optional<Clock::time_point> run_started_;
};

}  // namespace thermocell::sim
