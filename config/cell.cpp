#include "config/cell.hpp"

#include <vector>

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

std::string_view to_string(DeviceMode mode) {
  switch (mode) {
    case DeviceMode::Simulated: return "simulated";
    case DeviceMode::Hardware: return "hardware";
  }
  return "unknown";
}

std::string_view to_string(RealtimeConfig::Policy policy) {
  switch (policy) {
    case RealtimeConfig::Policy::Off: return "off";
    case RealtimeConfig::Policy::BestEffort: return "best_effort";
    case RealtimeConfig::Policy::Enforce: return "enforce";
  }
  return "unknown";
}

std::string_view to_string(ClockConfig::Kind kind) {
  switch (kind) {
    case ClockConfig::Kind::Steady: return "steady";
    case ClockConfig::Kind::Scaled: return "scaled";
  }
  return "unknown";
}

std::string_view to_string(LampsConfig::Profile profile) {
  switch (profile) {
    case LampsConfig::Profile::Setpoint: return "setpoint";
    case LampsConfig::Profile::Generator: return "generator";
  }
  return "unknown";
}

std::string_view to_string(ProjectorConfig::Mark mark) {
  switch (mark) {
    case ProjectorConfig::Mark::Circle: return "circle";
    case ProjectorConfig::Mark::Cross: return "cross";
  }
  return "unknown";
}

std::string_view to_string(RobotLinkConfig::EkiRole role) {
  switch (role) {
    case RobotLinkConfig::EkiRole::Client: return "client";
    case RobotLinkConfig::EkiRole::Server: return "server";
  }
  return "unknown";
}

}  // namespace thermocell::config
