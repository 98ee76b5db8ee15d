#pragma once

#include <functional>
#include <string>
#include <string_view>
#include <utility>
#include <variant>

#include "core/clock.hpp"
#include "core/fault.hpp"

namespace thermocell::drivers {

// Operations report failures as a typed Fault (core/fault.hpp).
using thermocell::Fault;
using thermocell::FaultException;
using thermocell::FaultSource;
using thermocell::FaultStatus;

struct Done {};

// The outcome of a device operation: a value or a Fault.
template <class T = Done>
class Result {
 public:
  Result(T value) : outcome_(std::move(value)) {}  // NOLINT(google-explicit-constructor)
  Result(Fault error) : outcome_(std::move(error)) {}  // NOLINT(google-explicit-constructor)

  bool ok() const { return std::holds_alternative<T>(outcome_); }
  explicit operator bool() const { return ok(); }
  const T& value() const {
    if (!ok()) throw FaultException(error());
    return std::get<T>(outcome_);
  }
  const Fault& error() const { return std::get<Fault>(outcome_); }

 private:
  std::variant<T, Fault> outcome_;
};

// When an operation must have completed, on the injected clock.
using Deadline = Clock::time_point;

// Completion handlers run on the event-loop thread that owns the driver, exactly
// once per operation: with the result, a Fault, or Timeout at the deadline.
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
  virtual void set_fault_handler(std::function<void(const Fault&)> handler) = 0;
};

}  // namespace thermocell::drivers
