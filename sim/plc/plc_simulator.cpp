#include "sim/plc/plc_simulator.hpp"

#include <modbus.h>

#include <cerrno>
#include <stdexcept>

namespace thermocell::sim {
namespace {

modbus_t* ctx(void* p) { return static_cast<modbus_t*>(p); }

}  // namespace

PlcSimulator::PlcSimulator(std::string host, std::uint16_t port, std::chrono::milliseconds heartbeat_period)
    : host_(std::move(host)), port_(port), heartbeat_period_(heartbeat_period) {}

PlcSimulator::~PlcSimulator() {
  stop_heartbeat();
  if (modbus_ != nullptr) {
    modbus_close(ctx(modbus_));
    modbus_free(ctx(modbus_));
  }
}

void PlcSimulator::connect() {
  modbus_ = modbus_new_tcp(host_.c_str(), port_);
  if (modbus_ == nullptr) throw std::runtime_error("PLC simulator: cannot create a Modbus context");
  modbus_set_response_timeout(ctx(modbus_), 1, 0);
  if (modbus_connect(ctx(modbus_)) != 0) {
    throw std::runtime_error("PLC simulator: cannot connect to " + host_ + ":" + std::to_string(port_) + ": " +
                             modbus_strerror(errno));
  }
  // Go on from the sequence number thermocell last acknowledged, so that a new
  // simulator (or a restarted PLC) is not taken for a repeat of the last command.
  sequence_ = status().acknowledged_sequence;
}

void PlcSimulator::write_register(int address, std::uint16_t value) {
  std::lock_guard lock(mutex_);
  if (modbus_write_register(ctx(modbus_), address, value) != 1) {
    throw std::runtime_error("PLC simulator: writing register " + std::to_string(address) + " failed: " +
                             modbus_strerror(errno));
  }
}

void PlcSimulator::start_heartbeat() {
  if (beating_.exchange(true)) return;
  heartbeat_ = std::thread([this] {
    while (beating_) {
      try {
        write_register(0, ++beat_);
      } catch (const std::exception&) {
        // The server may be gone; a real PLC keeps trying as well.
      }
      std::this_thread::sleep_for(heartbeat_period_);
    }
  });
}

void PlcSimulator::stop_heartbeat() {
  if (beating_.exchange(false) && heartbeat_.joinable()) heartbeat_.join();
}

void PlcSimulator::set_interlocks(bool door_closed, bool safety_circuit_ok) {
  write_register(5, static_cast<std::uint16_t>((door_closed ? 0x1 : 0) | (safety_circuit_ok ? 0x2 : 0)));
}

void PlcSimulator::set_plan(std::uint16_t plan_number) { write_register(4, plan_number); }

PlcSimulator::Answer PlcSimulator::command(PackMlCommand command, std::chrono::milliseconds timeout) {
  Answer answer;
  {
    std::lock_guard lock(mutex_);
    answer.sequence = ++sequence_ == 0 ? ++sequence_ : sequence_;
    const std::uint16_t words[2] = {static_cast<std::uint16_t>(command), answer.sequence};
    if (modbus_write_registers(ctx(modbus_), 1, 2, words) != 2) {
      throw std::runtime_error(std::string("PLC simulator: writing the command failed: ") + modbus_strerror(errno));
    }
  }
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < until) {
    const plc::StatusBlock s = status();
    if (s.acknowledged_sequence == answer.sequence) {
      answer.acknowledged = true;
      answer.result = s.command_result;
      return answer;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return answer;
}

plc::StatusBlock PlcSimulator::status() {
  std::array<std::uint16_t, plc::kStatusBlockSize> words{};
  std::lock_guard lock(mutex_);
  if (modbus_read_registers(ctx(modbus_), plc::kStatusBlockStart, plc::kStatusBlockSize, words.data()) != plc::kStatusBlockSize) {
    throw std::runtime_error(std::string("PLC simulator: reading the status block failed: ") + modbus_strerror(errno));
  }
  return plc::decode_status_block(words);
}

}  // namespace thermocell::sim
