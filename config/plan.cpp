#include "config/plan.hpp"

namespace thermocell::config {

std::string_view to_string(PoseMethod method) {
  switch (method) {
    case PoseMethod::Pnp: return "pnp";
    case PoseMethod::Robot: return "robot";
    case PoseMethod::Hybrid: return "hybrid";
  }
  return "unknown";
}

std::string_view to_string(FieldOrder order) {
  switch (order) {
    case FieldOrder::AsPlanned: return "as_planned";
    case FieldOrder::Spread: return "spread";
  }
  return "unknown";
}

std::string_view to_string(PartConfig::Kind kind) {
  switch (kind) {
    case PartConfig::Kind::MeshFile: return "mesh";
    case PartConfig::Kind::FlatPlate: return "flat_plate";
    case PartConfig::Kind::CylinderSector: return "cylinder_sector";
    case PartConfig::Kind::DomeSector: return "dome_sector";
  }
  return "unknown";
}

std::string_view to_string(RobotMotion::Kind kind) {
  switch (kind) {
    case RobotMotion::Kind::Ptp: return "ptp";
    case RobotMotion::Kind::Lin: return "lin";
  }
  return "unknown";
}

}  // namespace thermocell::config
