#include "protocols/plc_registers.hpp"

namespace thermocell::plc {

std::string_view to_string(UnitMode mode) {
  switch (mode) {
    case UnitMode::None: return "none";
    case UnitMode::Production: return "production";
    case UnitMode::Maintenance: return "maintenance";
    case UnitMode::Manual: return "manual";
  }
  return "unknown";
}

std::uint16_t stop_reason_code(FaultSource source) {
  switch (source) {
    case FaultSource::Operator: return 1;
    case FaultSource::Robot: return 2;
    case FaultSource::Lamps: return 3;
    case FaultSource::Projector: return 4;
    case FaultSource::Camera: return 5;
    case FaultSource::Plc: return 6;
    case FaultSource::Storage: return 7;
    case FaultSource::Reconstruction: return 8;
    case FaultSource::Sequencer: return 9;
  }
  return 9;
}

std::string_view to_string(CommandResult result) {
  switch (result) {
    case CommandResult::None: return "none";
    case CommandResult::Accepted: return "accepted";
    case CommandResult::InvalidInState: return "invalid in this state";
    case CommandResult::BlockedByInterlock: return "blocked by interlock";
    case CommandResult::Unknown: return "unknown command";
    case CommandResult::NothingToResume: return "nothing to resume";
  }
  return "unknown";
}

std::string_view to_string(JobResult result) {
  switch (result) {
    case JobResult::None: return "none";
    case JobResult::Pass: return "pass";
    case JobResult::DefectsFound: return "defects found";
    case JobResult::Aborted: return "aborted";
  }
  return "unknown";
}

CommandBlock decode_command_block(const std::array<std::uint16_t, kCommandBlockSize>& r) {
  CommandBlock b;
  b.plc_heartbeat = r[0];
  b.command = static_cast<PackMlCommand>(r[1]);
  b.sequence = r[2];
  b.unit_mode = static_cast<UnitMode>(r[3]);
  b.plan_number = r[4];
  b.door_closed = (r[5] & 0x1) != 0;
  b.safety_circuit_ok = (r[5] & 0x2) != 0;
  return b;
}

std::array<std::uint16_t, kCommandBlockSize> encode_command_block(const CommandBlock& b) {
  return {b.plc_heartbeat,
          static_cast<std::uint16_t>(b.command),
          b.sequence,
          static_cast<std::uint16_t>(b.unit_mode),
          b.plan_number,
          static_cast<std::uint16_t>((b.door_closed ? 0x1 : 0) | (b.safety_circuit_ok ? 0x2 : 0))};
}

std::array<std::uint16_t, kStatusBlockSize> encode_status_block(const StatusBlock& b) {
  return {b.heartbeat,     static_cast<std::uint16_t>(b.state),      b.acknowledged_sequence,
          static_cast<std::uint16_t>(b.command_result),            b.stop_reason,
          b.warnings,      b.current_field,                          b.total_fields,
          static_cast<std::uint16_t>(b.job_result),                b.defect_count};
}

StatusBlock decode_status_block(const std::array<std::uint16_t, kStatusBlockSize>& r) {
  StatusBlock b;
  b.heartbeat = r[0];
  b.state = static_cast<PackMlState>(r[1]);
  b.acknowledged_sequence = r[2];
  b.command_result = static_cast<CommandResult>(r[3]);
  b.stop_reason = r[4];
  b.warnings = r[5];
  b.current_field = r[6];
  b.total_fields = r[7];
  b.job_result = static_cast<JobResult>(r[8]);
  b.defect_count = r[9];
  return b;
}

}  // namespace thermocell::plc
