#include "core/fault.hpp"

#include "core/enum_names.hpp"

namespace thermocell {

std::string_view to_string(FaultSource source) {
  switch (source) {
    case FaultSource::Robot: return "robot";
    case FaultSource::Lamps: return "lamps";
    case FaultSource::Projector: return "projector";
    case FaultSource::Camera: return "camera";
    case FaultSource::Plc: return "plc";
    case FaultSource::Storage: return "storage";
    case FaultSource::Reconstruction: return "reconstruction";
    case FaultSource::Sequencer: return "sequencer";
    case FaultSource::Operator: return "operator";
  }
  return "unknown";
}

std::string_view to_string(FaultStatus status) {
  switch (status) {
    case FaultStatus::Ok: return "ok";
    case FaultStatus::Timeout: return "timeout";
    case FaultStatus::Disconnected: return "disconnected";
    case FaultStatus::ProtocolError: return "protocol error";
    case FaultStatus::DeviceFault: return "device fault";
    case FaultStatus::Refused: return "refused";
    case FaultStatus::InvalidState: return "invalid state";
    case FaultStatus::Cancelled: return "cancelled";
    case FaultStatus::SafetyStop: return "safety stop";
    case FaultStatus::ConfigurationError: return "configuration error";
    case FaultStatus::MeasurementVoid: return "measurement void";
  }
  return "unknown";
}

std::optional<FaultSource> fault_source_from_string(std::string_view name) {
  return enum_from_string(name, FaultSource::Operator);
}

std::optional<FaultStatus> fault_status_from_string(std::string_view name) {
  return enum_from_string(name, FaultStatus::MeasurementVoid);
}

std::string Fault::to_string() const {
  return std::string(thermocell::to_string(source)) + ": " + std::string(thermocell::to_string(status)) +
         (detail.empty() ? "" : ": " + detail);
}

FaultException::FaultException(Fault fault) : Error(fault.to_string()), fault_(std::move(fault)) {}

}  // namespace thermocell
