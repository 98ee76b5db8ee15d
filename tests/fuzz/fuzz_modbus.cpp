#include <cstdint>
#include <string_view>

#include "protocols/modbus.hpp"
#include "protocols/plc_registers.hpp"

// A stream from a lamp controller or to the PLC server, cut at the first byte's
// value, framed as both frame it; every request goes through the PLC server's
// check (what it accepts stays inside the register blocks, a write carries its
// count of values), and every register pair through the value decoder.
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::string_view bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  const std::size_t cut = data[0] % (bytes.size() + 1);
  thermocell::modbus::AduFramer framer;
  for (const auto part : {bytes.substr(0, cut), bytes.substr(cut)}) {
    const auto out = framer.feed(part);
    for (const auto& adu : out.adus) {
      if (adu.pdu.size() > 253) __builtin_trap();  // a PDU is at most 253 bytes (Modbus spec 4.1)
      const thermocell::plc::RequestVerdict v = thermocell::plc::check_request(adu.pdu);
      if (v.exception == 0) {
        const bool in_commands = v.address >= 0 && v.address + v.count <= thermocell::plc::kCommandBlockSize;
        const bool in_status = v.address >= thermocell::plc::kStatusBlockStart &&
                               v.address + v.count <= thermocell::plc::kStatusBlockStart + thermocell::plc::kStatusBlockSize;
        if (v.count < 1 || (v.write ? !in_commands : !(in_commands || in_status))) __builtin_trap();
        if (v.write && v.values.size() != static_cast<std::size_t>(v.count)) __builtin_trap();
      }
    }
    if (!out.error.empty()) break;
  }
  for (std::size_t i = 0; i + 4 <= size; i += 4) {
    const std::uint16_t words[2] = {static_cast<std::uint16_t>(data[i] << 8 | data[i + 1]),
                                    static_cast<std::uint16_t>(data[i + 2] << 8 | data[i + 3])};
    for (const auto type : {thermocell::modbus::ValueType::F32, thermocell::modbus::ValueType::S32}) {
      thermocell::modbus::Register r;
      r.type = type;
      thermocell::modbus::decode(r, words, thermocell::modbus::WordOrder::LowFirst);
    }
  }
  return 0;
}
