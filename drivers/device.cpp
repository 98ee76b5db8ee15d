#include "drivers/device.hpp"

namespace thermocell::drivers {

std::string_view to_string(LifecycleState state) {
  switch (state) {
    case LifecycleState::Unconfigured: return "unconfigured";
    case LifecycleState::Inactive: return "inactive";
    case LifecycleState::Active: return "active";
    case LifecycleState::Error: return "error";
  }
  return "unknown";
}

}  // namespace thermocell::drivers
