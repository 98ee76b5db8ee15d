#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "core/fault.hpp"
#include "protocols/packml.hpp"

// The PLC's view of thermocell: holding registers of thermocell's Modbus TCP
// server, documented for the PLC programmer in drivers/plc/REGISTER_MAP.md. The
// PLC writes the command block (0-5); thermocell writes the status block
// (100-109), which is read-only for the PLC.
namespace thermocell::plc {

inline constexpr std::uint16_t kCommandBlockStart = 0;
inline constexpr std::uint16_t kCommandBlockSize = 6;
inline constexpr std::uint16_t kStatusBlockStart = 100;
// Register 105, the warnings bit field (REGISTER_MAP.md).
inline constexpr std::uint16_t kWarningInterlocksOpen = 1 << 0;
inline constexpr std::uint16_t kWarningPlcHeartbeatStale = 1 << 1;
inline constexpr std::uint16_t kWarningLampsOffUnconfirmed = 1 << 2;  // an alarm: Reset is refused
inline constexpr std::uint16_t kStatusBlockSize = 10;

enum class UnitMode : std::uint16_t { None = 0, Production = 1, Maintenance = 2, Manual = 3 };  // PackML unit modes
std::string_view to_string(UnitMode mode);

// Command block, written by the PLC. `command` and `sequence` are written in the
// same request (function 16 over registers 1-2); a command runs once per new
// sequence number.
struct CommandBlock {
  std::uint16_t plc_heartbeat = 0;  // incremented by the PLC every cycle
  PackMlCommand command = PackMlCommand::None;
  std::uint16_t sequence = 0;
  UnitMode unit_mode = UnitMode::None;
  std::uint16_t plan_number = 0;
  bool door_closed = false;        // interlocks, register 5 bit 0
  bool safety_circuit_ok = false;  // register 5 bit 1
};

enum class CommandResult : std::uint16_t {
  None = 0,
  Accepted = 1,
  InvalidInState = 2,
  BlockedByInterlock = 3,
  Unknown = 4,
  NothingToResume = 5,  // Resume, but the selected plan has no resumable job
};
std::string_view to_string(CommandResult result);

enum class JobResult : std::uint16_t { None = 0, Pass = 1, DefectsFound = 2, Aborted = 3 };
std::string_view to_string(JobResult result);

// Status block, written by thermocell.
struct StatusBlock {
  std::uint16_t heartbeat = 0;  // incremented by thermocell every publication
  PackMlState state = PackMlState::Stopped;
  std::uint16_t acknowledged_sequence = 0;
  CommandResult command_result = CommandResult::None;
  std::uint16_t stop_reason = 0;  // code, see REGISTER_MAP.md
  std::uint16_t warnings = 0;     // bit field, see REGISTER_MAP.md
  std::uint16_t current_field = 0;
  std::uint16_t total_fields = 0;
  JobResult job_result = JobResult::None;
  std::uint16_t defect_count = 0;
};

// Register 104, what ended the last run (REGISTER_MAP.md): a code per fault source.
std::uint16_t stop_reason_code(FaultSource source);

// `registers`: the command block as read from the server's table. Unknown
// command numbers decode as they are; the server answers them with Unknown.
CommandBlock decode_command_block(const std::array<std::uint16_t, kCommandBlockSize>& registers);
std::array<std::uint16_t, kCommandBlockSize> encode_command_block(const CommandBlock& block);  // for the PLC simulator
std::array<std::uint16_t, kStatusBlockSize> encode_status_block(const StatusBlock& block);
StatusBlock decode_status_block(const std::array<std::uint16_t, kStatusBlockSize>& registers);  // for the PLC simulator

// What the PLC server does with one request PDU (Modbus Application Protocol
// V1.1b3 6.3, 6.6, 6.12): the exception to answer (0: none), or the registers it
// reads or writes. A write whose quantity and byte count disagree is exception 3
// and writes nothing; writes reach the command block only, reads either block.
struct RequestVerdict {
  int exception = 0;       // 1 illegal function, 2 illegal address, 3 illegal value
  bool write = false;
  int address = 0;
  int count = 0;
  std::vector<std::uint16_t> values;  // a write's values, `count` of them
};
RequestVerdict check_request(std::span<const std::uint8_t> pdu);

}  // namespace thermocell::plc
