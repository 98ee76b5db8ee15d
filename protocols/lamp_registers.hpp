#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "protocols/modbus.hpp"

namespace thermocell {

// Where a lamp power controller keeps what thermocell reads and writes. Two
// profiles: `setpoint` devices take a power setpoint that thermocell streams along
// the lock-in sine; `generator` devices run the sine themselves from frequency,
// amplitude and offset registers and a run register. Loaded from
// config/lamps/*.yaml: the map is configuration, not code.
struct LampRegisterMap {
  enum class Profile { Setpoint, Generator };
  std::string name;
  Profile profile = Profile::Setpoint;
  modbus::WordOrder word_order = modbus::WordOrder::HighFirst;
  modbus::Register power_setpoint;  // % of full power (setpoint profile; the generator ignores it)
  modbus::Register power_actual;    // % measured by the device
  modbus::Register status;          // bit field, bits below
  modbus::Register watchdog_ms;     // communication watchdog; 0 disarms
  std::optional<modbus::Register> frequency_hz;  // generator profile
  std::optional<modbus::Register> amplitude_pct;
  std::optional<modbus::Register> offset_pct;
  std::optional<modbus::Register> run;  // 1 starts the sine at zero phase, 0 stops it and the power
  // The device's own limit on continuous power, in seconds (0 disarms), where it
  // has one: it switches off by itself after this long, whatever thermocell sends.
  std::optional<modbus::Register> max_on_time_s;
  int on_bit = 0;
  int over_temperature_bit = 1;
  int device_fault_bit = 2;

  // One past the highest register the map uses.
  std::uint16_t span() const;
};

}  // namespace thermocell
