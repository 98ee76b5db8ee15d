#pragma once

#include <optional>

#include "drivers/device.hpp"

namespace thermocell::drivers {

// Sinusoidal lock-in excitation: power(t) = offset + amplitude * cos(2 pi f (t - t0)).
struct ExcitationCommand {
  double frequency_hz = 0;
  double amplitude_pct = 0;
  double offset_pct = 0;
  Clock::duration max_on_time{};  // the driver switches off by itself after this
};

struct ExcitationStarted {
  Clock::time_point phase_reference;  // t0, the time of zero phase the demodulator refers to
  // How far the device's true start may lie from phase_reference: a generator
  // started by a request is known only within the round trip that started it.
  Clock::duration uncertainty{};
};

struct LampReadback {
  double commanded_pct = 0;
  double measured_pct = 0;
  bool over_temperature = false;
  bool device_fault = false;
  Clock::time_point at;
};

class Lamps : public Device {
 public:
  virtual void start(const ExcitationCommand& command, Deadline deadline, Completion<ExcitationStarted> done) = 0;
  // Power to 0 %, completing only once a read-back confirms it.
  virtual void off(Deadline deadline, Completion<LampReadback> done) = 0;
  virtual LampReadback last_readback() const = 0;
  // Set from an off the device did not confirm until one it confirms: the lamps may
  // be on. The cell raises an alarm and refuses Reset meanwhile.
  virtual std::optional<Fault> unconfirmed_off() const = 0;
};

}  // namespace thermocell::drivers
