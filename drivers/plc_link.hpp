#pragma once

#include <cstdint>
#include <functional>

#include "drivers/device.hpp"
#include "protocols/packml.hpp"

namespace thermocell::drivers {

struct PlcRequest {
  PackMlCommand command = PackMlCommand::None;
  std::uint16_t sequence = 0;  // each sequence number is executed once
  int plan_number = 0;
};

enum class CommandResult : std::uint16_t {
  None = 0,
  Accepted = 1,
  InvalidInState = 2,
  BlockedByInterlock = 3,
  Unknown = 4,
};
std::string_view to_string(CommandResult result);

enum class JobResult : std::uint16_t { None = 0, Pass = 1, DefectsFound = 2, Aborted = 3 };
std::string_view to_string(JobResult result);

struct Interlocks {
  bool door_closed = false;
  bool safety_circuit_ok = false;
  bool all_ok() const { return door_closed && safety_circuit_ok; }
};

// What thermocell shows the PLC.
struct CellStatus {
  PackMlState state = PackMlState::Stopped;
  std::uint16_t stop_reason = 0;
  std::uint16_t warnings = 0;
  int current_field = 0;
  int total_fields = 0;
  JobResult job_result = JobResult::None;
  int defect_count = 0;
};

class PlcLink : public Device {
 public:
  // The sequencer decides; the link acknowledges with its answer.
  virtual void set_command_handler(std::function<CommandResult(const PlcRequest&)> handler) = 0;
  virtual void publish(const CellStatus& status) = 0;
  virtual Interlocks interlocks() const = 0;
};

}  // namespace thermocell::drivers
