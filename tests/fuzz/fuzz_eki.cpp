#include <cstdint>
#include <string_view>

#include "protocols/kuka_eki.hpp"

// Bytes from the robot's EKI socket, framed and decoded as the driver does, and
// the same bytes as the KRL side would decode a command.
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  thermocell::eki::Framer framer;
  const auto out = framer.feed(bytes);
  for (const auto& message : out.messages) thermocell::eki::decode_robot(message);
  thermocell::eki::decode_robot(bytes);
  thermocell::eki::decode_command(bytes);
  return 0;
}
