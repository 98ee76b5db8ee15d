#include "core/fault.hpp"

#include "core/enum_names.hpp"

namespace thermocell {

constexpr std::string_view kFaultSourceNames[] = {"robot",   "lamps",          "projector", "camera",  "plc",
                                                  "storage", "reconstruction", "sequencer", "operator"};

std::string_view to_string(FaultSource source) {
  return name_at(kFaultSourceNames, source);
}

constexpr std::string_view kFaultStatusNames[] = {
    "ok",        "timeout",     "disconnected",        "protocol error",  "device fault", "refused", "invalid state",
    "cancelled", "safety stop", "configuration error", "measurement void"};

std::string_view to_string(FaultStatus status) {
  return name_at(kFaultStatusNames, status);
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
