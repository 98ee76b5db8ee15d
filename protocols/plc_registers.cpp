#include "protocols/plc_registers.hpp"

#include "core/enum_names.hpp"

namespace thermocell::plc {

constexpr std::string_view kUnitModeNames[] = {"none", "production", "maintenance", "manual"};

std::string_view to_string(UnitMode mode) {
  return name_at(kUnitModeNames, mode);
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

constexpr std::string_view kCommandResultNames[] = {
    "none", "accepted", "invalid in this state", "blocked by interlock", "unknown command", "nothing to resume"};

std::string_view to_string(CommandResult result) {
  return name_at(kCommandResultNames, result);
}

constexpr std::string_view kJobResultNames[] = {"none", "pass", "defects found", "aborted"};

std::string_view to_string(JobResult result) {
  return name_at(kJobResultNames, result);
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

namespace {

bool in_command_block(int first, int count) {
  return first >= kCommandBlockStart && first + count <= kCommandBlockStart + kCommandBlockSize;
}
bool in_status_block(int first, int count) {
  return first >= kStatusBlockStart && first + count <= kStatusBlockStart + kStatusBlockSize;
}

}  // namespace

RequestVerdict check_request(std::span<const std::uint8_t> pdu) {
  RequestVerdict v;
  if (pdu.empty()) {
    v.exception = 1;
    return v;
  }
  const int function = pdu[0];
  const auto word = [&](std::size_t i) { return i + 1 < pdu.size() ? pdu[i] << 8 | pdu[i + 1] : -1; };
  if (function != 0x03 && function != 0x06 && function != 0x10) {
    v.exception = 1;
    return v;
  }
  v.write = function != 0x03;
  v.address = word(1);
  v.count = function == 0x06 ? 1 : word(3);
  bool well_formed = pdu.size() == 5 && (function == 0x06 || (v.count >= 1 && v.count <= 125));
  if (function == 0x10) {
    well_formed = pdu.size() >= 6 && v.count >= 1 && v.count <= 123 && pdu[5] == 2 * v.count &&
                  pdu.size() == 6 + 2 * static_cast<std::size_t>(v.count);
  }
  if (!well_formed) {
    v.exception = 3;
    return v;
  }
  // The status block is thermocell's; the gap between the blocks is nobody's.
  if (v.write ? !in_command_block(v.address, v.count)
              : !(in_command_block(v.address, v.count) || in_status_block(v.address, v.count))) {
    v.exception = 2;
    return v;
  }
  if (function == 0x06) v.values.push_back(static_cast<std::uint16_t>(word(3)));
  if (function == 0x10) {
    for (int i = 0; i < v.count; ++i) v.values.push_back(static_cast<std::uint16_t>(word(6 + 2 * static_cast<std::size_t>(i))));
  }
  return v;
}

}  // namespace thermocell::plc
