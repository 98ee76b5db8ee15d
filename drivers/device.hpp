#pragma once

#include <atomic>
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

// One lifecycle for every driver (ros2_control's hardware components), driven from
// outside and owned here: a driver implements the on_* steps and reports their
// results; the transitions below are made by Device, never by the driver.
//   Unconfigured | Inactive | Error --configure ok--> Inactive   (failed: Error)
//   Active --configure--> deactivate first, then configure      (a Reset after Complete)
//   Inactive --activate ok--> Active                            (failed: stays Inactive)
//   Active --deactivate / make_safe--> Inactive, whatever the step answered
//   any but Unconfigured --raise_fault--> Error
enum class LifecycleState { Unconfigured, Inactive, Active, Error };
std::string_view to_string(LifecycleState state);

class Device {
 public:
  virtual ~Device() = default;

  virtual std::string_view name() const = 0;
  LifecycleState state() const { return state_.load(); }

  // Open the link and check that the device is the configured one.
  void configure(Deadline deadline, Completion<> done);
  // Arm it for work (watchdogs, streams, RSI).
  void activate(Deadline deadline, Completion<> done);
  // Leave work, with the device in its safe state.
  void deactivate(Deadline deadline, Completion<> done);
  // Whatever the state and whatever failed: put the device in its safe state as far
  // as the link allows (lamps off, projector blank, robot stopped). Aborting calls
  // this on every device; it reports what it could not do rather than giving up.
  void make_safe(Deadline deadline, Completion<> done);

  // A fault the device raises on its own (over-temperature, E-stop, lost stream),
  // outside any operation. Called on the event-loop thread.
  void set_fault_handler(std::function<void(const Fault&)> handler) { on_fault_ = std::move(handler); }

 protected:
  virtual void on_configure(Deadline deadline, Completion<> done) = 0;
  // A device with nothing to arm or to leave needs no step of its own; one whose
  // safe state is its inactive one makes itself safe by deactivating.
  virtual void on_activate(Deadline, Completion<> done) { done(Done{}); }
  virtual void on_deactivate(Deadline, Completion<> done) { done(Done{}); }
  virtual void on_make_safe(Deadline deadline, Completion<> done) { on_deactivate(deadline, std::move(done)); }

  enum class Notify { Always, IfActive };
  // The device failed by itself (a link lost, an E-stop): Error. The fault handler
  // hears of it always, or only when it failed at work (a projector link that drops
  // while the cell is idle is found again by the next Reset).
  void raise_fault(const Fault& fault, Notify notify = Notify::Always);
  // A fault of the cell this device watches (the PLC's heartbeat went stale), not of
  // the device: the handler hears of it, the device stays as it is.
  void report_fault(const Fault& fault) {
    if (on_fault_) on_fault_(fault);
  }
  // A device that brought itself back after a fault (the camera re-opened with its
  // configuration) is Inactive again; the next Reset activates it.
  void recovered();

 private:
  std::atomic<LifecycleState> state_{LifecycleState::Unconfigured};
  std::function<void(const Fault&)> on_fault_;
};

}  // namespace thermocell::drivers
