#include "drivers/device.hpp"

namespace thermocell::drivers {

std::string_view to_string(DeviceStatus status) {
  switch (status) {
    case DeviceStatus::Ok: return "ok";
    case DeviceStatus::Timeout: return "timeout";
    case DeviceStatus::Disconnected: return "disconnected";
    case DeviceStatus::ProtocolError: return "protocol error";
    case DeviceStatus::DeviceFault: return "device fault";
    case DeviceStatus::Refused: return "refused";
    case DeviceStatus::InvalidState: return "invalid state";
    case DeviceStatus::Cancelled: return "cancelled";
    case DeviceStatus::SafetyStop: return "safety stop";
    case DeviceStatus::ConfigurationError: return "configuration error";
  }
  return "unknown";
}

std::string_view to_string(LifecycleState state) {
  switch (state) {
    case LifecycleState::Unconfigured: return "unconfigured";
    case LifecycleState::Inactive: return "inactive";
    case LifecycleState::Active: return "active";
    case LifecycleState::Error: return "error";
  }
  return "unknown";
}

std::string DeviceError::to_string() const {
  return device + ": " + std::string(drivers::to_string(status)) + (detail.empty() ? "" : ": " + detail);
}

DeviceException::DeviceException(DeviceError error) : Error(error.to_string()), error_(std::move(error)) {}

}  // namespace thermocell::drivers
