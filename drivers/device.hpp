#pragma once

#include <functional>
#include <string>
#include <string_view>
#include <utility>
#include <variant>

#include "config/clock.hpp"
#include "config/error.hpp"

namespace thermocell::drivers {

// Every device failure maps to one of these (like modbus_strerror's table), so the
// sequencer, the journal and the PLC stop reason speak one vocabulary.
enum class DeviceStatus {
  Ok,
  Timeout,          // no answer before the deadline
  Disconnected,     // the link dropped or could not be opened
  ProtocolError,    // an answer we cannot parse or did not expect
  DeviceFault,      // the device reports a fault (over-temperature, drive error)
  Refused,          // the device or its safety refused the command
  InvalidState,     // the command is not allowed in the driver's lifecycle state
  Cancelled,        // superseded or aborted by us (stop, shutdown)
  SafetyStop,       // E-stop, safety circuit, protective stop
  ConfigurationError,
};
std::string_view to_string(DeviceStatus status);

struct DeviceError {
  std::string device;  // "robot", "lamps", ...
  DeviceStatus status = DeviceStatus::Ok;
  std::string detail;  // what happened, in words a maintenance engineer can act on
  std::string to_string() const;
};

// Thrown only at setup (composition, configure from the daemon's start); in the
// cycle, operations return DeviceError through their completion instead.
class DeviceException : public Error {
 public:
  explicit DeviceException(DeviceError error);
  const DeviceError& error() const { return error_; }

 private:
  DeviceError error_;
};

struct Done {};

// The outcome of a device operation: a value or a DeviceError.
template <class T = Done>
class Result {
 public:
  Result(T value) : outcome_(std::move(value)) {}  // NOLINT(google-explicit-constructor)
  Result(DeviceError error) : outcome_(std::move(error)) {}  // NOLINT(google-explicit-constructor)

  bool ok() const { return std::holds_alternative<T>(outcome_); }
  explicit operator bool() const { return ok(); }
  const T& value() const {
    if (!ok()) throw DeviceException(error());
    return std::get<T>(outcome_);
  }
  const DeviceError& error() const { return std::get<DeviceError>(outcome_); }

 private:
  std::variant<T, DeviceError> outcome_;
};

// When an operation must have completed, on the injected clock.
using Deadline = Clock::time_point;

// Completion handlers run on the event-loop thread that owns the driver, exactly
// once per operation: with the result, a DeviceError, or Timeout at the deadline.
template <class T = Done>
using Completion = std::function<void(Result<T>)>;

// One lifecycle for every driver (ros2_control's hardware components):
//   Unconfigured --configure--> Inactive --activate--> Active --deactivate--> Inactive
//   any --(fault)--> Error --make_safe--> Error (safe) --configure--> Inactive
enum class LifecycleState { Unconfigured, Inactive, Active, Error };
std::string_view to_string(LifecycleState state);

class Device {
 public:
  virtual ~Device() = default;

  virtual std::string_view name() const = 0;
  virtual LifecycleState state() const = 0;

  // Open the link and check that the device is the configured one.
  virtual void configure(Deadline deadline, Completion<> done) = 0;
  // Arm it for work (watchdogs, streams, RSI).
  virtual void activate(Deadline deadline, Completion<> done) = 0;
  // Leave work, with the device in its safe state.
  virtual void deactivate(Deadline deadline, Completion<> done) = 0;
  // Whatever the state and whatever failed: put the device in its safe state as far
  // as the link allows (lamps off, projector blank, robot stopped). Aborting calls
  // this on every device; it reports what it could not do rather than giving up.
  virtual void make_safe(Deadline deadline, Completion<> done) = 0;

  // A fault the device raises on its own (over-temperature, E-stop, lost stream),
  // outside any operation. Called on the event-loop thread.
  virtual void set_fault_handler(std::function<void(const DeviceError&)> handler) = 0;
};

}  // namespace thermocell::drivers
