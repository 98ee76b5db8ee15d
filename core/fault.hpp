#pragma once

#include <optional>
#include <string>
#include <string_view>

#include "core/error.hpp"

// A fault is data, not prose (STYLE.md "Errors"): where it comes from and what kind
// of failure it is are enums that code branches on (stop codes, PLC results,
// retries, report fields); the detail is only for people, and nothing reads meaning
// back out of it.
namespace thermocell {

// The device or subsystem a fault comes from. The first five are the cell's devices.
enum class FaultSource {
  Robot,
  Lamps,
  Projector,
  Camera,
  Plc,
  Storage,         // the job directory: a write, an fsync, free space
  Reconstruction,  // the worker pool building poses, model and report
  Sequencer,       // the job's own logic: a refused transition, a deadline of its own
  Operator,        // an operator's or the PLC's command (Abort, Stop)
};
std::string_view to_string(FaultSource source);

// Every failure maps to one of these (like modbus_strerror's table).
enum class FaultStatus {
  Ok,
  Timeout,          // no answer before the deadline
  Disconnected,     // the link dropped or could not be opened
  ProtocolError,    // an answer we cannot parse or did not expect
  DeviceFault,      // the device reports a fault (over-temperature, drive error)
  Refused,          // the device or its safety refused the command
  InvalidState,     // the command is not allowed in the driver's lifecycle state
  Cancelled,        // superseded or aborted by us (stop, shutdown, an operator's Abort)
  SafetyStop,       // E-stop, safety circuit, protective stop
  ConfigurationError,
  // Every device worked but the measurement cannot be used (a frame lost, a lock-in
  // record not valid, the robot crept): the field is measured again.
  MeasurementVoid,
};
std::string_view to_string(FaultStatus status);
// The names to_string gives, back to the enums (the journal's fault records); nothing
// for a name that is none of them.
std::optional<FaultSource> fault_source_from_string(std::string_view name);
std::optional<FaultStatus> fault_status_from_string(std::string_view name);

struct Fault {
  FaultSource source = FaultSource::Sequencer;
  FaultStatus status = FaultStatus::Ok;
  std::string detail;  // what happened, in words a maintenance engineer can act on

  // "robot: timeout: DETAIL", for logs, the journal and the operator.
  std::string to_string() const;
};

// Thrown only at setup (composition, configure from the daemon's start); in the
// cycle, operations return the Fault through their completion instead.
class FaultException : public Error {
 public:
  explicit FaultException(Fault fault);
  const Fault& fault() const { return fault_; }

 private:
  Fault fault_;
};

}  // namespace thermocell
