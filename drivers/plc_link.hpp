#pragma once

#include <cstdint>
#include <functional>

#include "drivers/device.hpp"
#include "protocols/packml.hpp"
#include "protocols/plc_registers.hpp"

namespace thermocell::drivers {

struct PlcRequest {
  PackMlCommand command = PackMlCommand::None;
  std::uint16_t sequence = 0;  // each sequence number is executed once
  int plan_number = 0;
};

using plc::CommandResult;
using plc::JobResult;

struct Interlocks {
  bool door_closed = false;
  bool safety_circuit_ok = false;
  bool all_ok() const { return door_closed && safety_circuit_ok; }
};

// What thermocell shows the PLC (the status block of the register map).
using CellStatus = plc::StatusBlock;

class PlcLink : public Device {
 public:
  // The sequencer decides; the link acknowledges with its answer.
  virtual void set_command_handler(std::function<CommandResult(const PlcRequest&)> handler) = 0;
  virtual void publish(const CellStatus& status) = 0;
  virtual Interlocks interlocks() const = 0;
  // The PLC's heartbeat has not changed for heartbeat_timeout_ms (a fault is reported
  // each such period); false again once it moves.
  virtual bool heartbeat_stale() const = 0;
};

}  // namespace thermocell::drivers
