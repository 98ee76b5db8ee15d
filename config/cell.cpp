#include "config/cell.hpp"

#include <vector>

#include "core/enum_names.hpp"

namespace thermocell::config {

namespace {

std::vector<DeviceMode> device_modes(const CellConfig& cell) {
  std::vector<DeviceMode> modes{cell.robot.mode, cell.lamps.mode, cell.camera.mode, cell.plc.mode};
  for (const ProjectorConfig& p : cell.projectors) modes.push_back(p.mode);
  return modes;
}

}  // namespace

ProjectorSite ProjectorConfig::site() const {
  ProjectorSite s;
  s.name = name;
  s.position_mm = position_mm;
  s.axis = (aim_mm - position_mm).normalized();
  s.field_of_view_deg = field_of_view_deg;
  s.min_range_mm = min_range_mm;
  s.max_range_mm = max_range_mm;
  s.min_incidence_deg = min_incidence_deg;
  return s;
}

bool CellConfig::any_simulated() const {
  for (DeviceMode m : device_modes(*this)) {
    if (m == DeviceMode::Simulated) return true;
  }
  return false;
}

bool CellConfig::all_simulated() const {
  for (DeviceMode m : device_modes(*this)) {
    if (m != DeviceMode::Simulated) return false;
  }
  return true;
}

constexpr std::string_view kDeviceModeNames[] = {"simulated", "hardware"};

std::string_view to_string(DeviceMode mode) {
  return name_at(kDeviceModeNames, mode);
}

constexpr std::string_view kRealtimeConfigPolicyNames[] = {"off", "best_effort", "enforce"};

std::string_view to_string(RealtimeConfig::Policy policy) {
  return name_at(kRealtimeConfigPolicyNames, policy);
}

constexpr std::string_view kClockConfigKindNames[] = {"steady", "scaled"};

std::string_view to_string(ClockConfig::Kind kind) {
  return name_at(kClockConfigKindNames, kind);
}

constexpr std::string_view kLampsConfigProfileNames[] = {"setpoint", "generator"};

std::string_view to_string(LampsConfig::Profile profile) {
  return name_at(kLampsConfigProfileNames, profile);
}

constexpr std::string_view kProjectorConfigMarkNames[] = {"circle", "cross"};

std::string_view to_string(ProjectorConfig::Mark mark) {
  return name_at(kProjectorConfigMarkNames, mark);
}

constexpr std::string_view kRobotLinkConfigEkiRoleNames[] = {"client", "server"};

std::string_view to_string(RobotLinkConfig::EkiRole role) {
  return name_at(kRobotLinkConfigEkiRoleNames, role);
}

}  // namespace thermocell::config
