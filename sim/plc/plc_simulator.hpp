#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "protocols/plc_registers.hpp"

// The cell PLC, played over Modbus TCP against thermocell's PLC server: a
// heartbeat on its own thread, interlock bits, and commands written with their
// sequence number in one request, then the acknowledgement polled, as
// drivers/plc/REGISTER_MAP.md tells a PLC programmer to do.
namespace thermocell::sim {

class PlcSimulator {
 public:
  PlcSimulator(std::string host, std::uint16_t port, std::chrono::milliseconds heartbeat_period = std::chrono::milliseconds(100));
  ~PlcSimulator();
  PlcSimulator(const PlcSimulator&) = delete;
  PlcSimulator& operator=(const PlcSimulator&) = delete;

  // Connects; throws std::runtime_error naming the endpoint when it cannot.
  void connect();
  void start_heartbeat();
  void stop_heartbeat();  // the PLC "dies": thermocell must see a stale heartbeat
  void set_interlocks(bool door_closed, bool safety_circuit_ok);
  void set_plan(std::uint16_t plan_number);

  struct Answer {
    bool acknowledged = false;  // within the timeout
    std::uint16_t sequence = 0;
    plc::CommandResult result = plc::CommandResult::None;
  };
  // Writes command and a new sequence number together and waits for the acknowledgement.
  Answer command(PackMlCommand command, std::chrono::milliseconds timeout = std::chrono::milliseconds(2000));
  plc::StatusBlock status();

 private:
  void write_register(int address, std::uint16_t value);

  std::string host_;
  std::uint16_t port_;
  std::chrono::milliseconds heartbeat_period_;
  void* modbus_ = nullptr;  // modbus_t; every use under mutex_
  std::mutex mutex_;
  std::thread heartbeat_;
  std::atomic<bool> beating_{false};
  std::uint16_t beat_ = 0;
  std::uint16_t sequence_ = 0;
};

}  // namespace thermocell::sim
