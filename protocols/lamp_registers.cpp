#include "protocols/lamp_registers.hpp"

#include <algorithm>

namespace thermocell {

std::uint16_t LampRegisterMap::span() const {
  std::size_t end = 0;
  const auto extend = [&end](const modbus::Register& r) {
    end = std::max(end, static_cast<std::size_t>(r.address) + modbus::word_count(r.type));
  };
  for (const auto* r : {&power_setpoint, &power_actual, &status, &watchdog_ms}) extend(*r);
  for (const auto* r : {&frequency_hz, &amplitude_pct, &offset_pct, &run, &max_on_time_s}) {
    if (*r) extend(**r);
  }
  return static_cast<std::uint16_t>(end);
}

}  // namespace thermocell
