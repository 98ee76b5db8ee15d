#include <cstdint>
#include <string_view>

#include "protocols/kuka_rsi.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view datagram(reinterpret_cast<const char*>(data), size);
  thermocell::rsi::RobotPacket robot;
  thermocell::rsi::parse_robot(datagram, robot);
  thermocell::rsi::SensorPacket sensor;
  thermocell::rsi::parse_sensor(datagram, sensor);
  return 0;
}
