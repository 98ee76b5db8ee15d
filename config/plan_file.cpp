#include <yaml-cpp/yaml.h>

#include "config/load.hpp"
#include "config/yaml_writer.hpp"
#include "reconstruction/geometry/frames.hpp"

namespace thermocell::config {
namespace fs = std::filesystem;

namespace {

void emit_kuka(YAML::Emitter& out, const Rigid3d& pose) {
  const KukaPose k = to_kuka(pose);
  out << YAML::Flow << YAML::BeginSeq << round_to(k.x_mm, 1e-3) << round_to(k.y_mm, 1e-3) << round_to(k.z_mm, 1e-3)
      << round_to(k.a_deg, 1e-4) << round_to(k.b_deg, 1e-4) << round_to(k.c_deg, 1e-4) << YAML::EndSeq;
}

// Relative to the plan, as the loader resolves it, so that the plan and its files move together.
std::string path_from(const fs::path& plan_dir, const fs::path& file) {
  const fs::path absolute = fs::absolute(file).lexically_normal();
  const fs::path relative = absolute.lexically_relative(fs::absolute(plan_dir).lexically_normal());
  return (relative.empty() ? absolute : relative).generic_string();
}

void emit_part(YAML::Emitter& out, const PartConfig& part, const fs::path& plan_dir) {
  out << YAML::Flow << YAML::BeginMap;
  if (part.kind == PartConfig::Kind::MeshFile) {
    out << YAML::Key << "mesh" << YAML::Value << path_from(plan_dir, part.mesh_file);
    if (is_cad_file(part.mesh_file)) {
      out << YAML::Key << "tessellation" << YAML::Value << YAML::BeginMap << YAML::Key << "chordal_tolerance_mm"
          << YAML::Value << part.tessellation.chordal_tolerance_mm << YAML::Key << "vertex_spacing_mm" << YAML::Value
          << part.tessellation.vertex_spacing_mm << YAML::EndMap;
    }
  } else {
    out << YAML::Key << "surface" << YAML::Value << YAML::BeginMap;
    out << YAML::Key << "kind" << YAML::Value << std::string(to_string(part.kind));
    if (part.kind != PartConfig::Kind::FlatPlate) out << YAML::Key << "radius_mm" << YAML::Value << part.radius_mm;
    out << YAML::Key << "length_mm" << YAML::Value << part.length_mm;
    if (part.kind != PartConfig::Kind::DomeSector) out << YAML::Key << "width_mm" << YAML::Value << part.width_mm;
    out << YAML::Key << "vertex_spacing_mm" << YAML::Value << part.vertex_spacing_mm << YAML::EndMap;
  }
  out << YAML::EndMap;
}

}  // namespace

void save_plan(const fs::path& file, const PlanConfig& plan, const std::string& comment) {
  YAML::Emitter out;
  out.SetDoublePrecision(10);
  out << YAML::BeginMap;
  out << YAML::Key << "format" << YAML::Value << "thermocell-plan-v1";
  out << YAML::Key << "name" << YAML::Value << plan.name;
  if (!comment.empty()) out << YAML::Key << "comment" << YAML::Value << YAML::Literal << comment;
  out << YAML::Key << "part" << YAML::Value;
  const fs::path plan_dir = file.parent_path().empty() ? fs::path(".") : file.parent_path();
  emit_part(out, plan.part, plan_dir);
  out << YAML::Key << "material" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key << "name" << YAML::Value
      << plan.material << YAML::Key << "diffusivity_mm2_s" << YAML::Value << plan.diffusivity_mm2_s << YAML::Key
      << "conductivity_w_mk" << YAML::Value << plan.conductivity_w_mk << YAML::Key << "thickness_mm" << YAML::Value
      << plan.thickness_mm << YAML::Key << "in_plane_anisotropy" << YAML::Value << plan.in_plane_anisotropy << YAML::EndMap;

  out << YAML::Key << "robot" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "base" << YAML::Value << plan.robot.base_number;
  out << YAML::Key << "tool" << YAML::Value << plan.robot.tool_number;
  out << YAML::Key << "motion" << YAML::Value << std::string(to_string(plan.robot.motion));
  out << YAML::Key << "speed_pct" << YAML::Value << plan.robot.speed_pct << YAML::EndMap;

  out << YAML::Key << "pose_method" << YAML::Value << std::string(to_string(plan.pose_method));
  out << YAML::Key << "field_order" << YAML::Value << std::string(to_string(plan.field_order));
  out << YAML::Key << "excitation" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key << "offset_pct"
      << YAML::Value << plan.excitation.offset_pct << YAML::Key << "amplitude_pct" << YAML::Value
      << plan.excitation.amplitude_pct << YAML::EndMap;
  out << YAML::Key << "lockin" << YAML::Value << YAML::BeginSeq;
  for (const LockInStep& s : plan.lockin) {
    out << YAML::Flow << YAML::BeginMap << YAML::Key << "frequency_hz" << YAML::Value << s.frequency_hz << YAML::Key
        << "transient_periods" << YAML::Value << s.transient_periods << YAML::Key << "measurement_periods"
        << YAML::Value << s.measurement_periods << YAML::Key << "frame_rate_hz" << YAML::Value << s.frame_rate_hz
        << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::Key << "frames_per_reference_point" << YAML::Value << plan.frames_per_reference_point;
  if (!plan.overlays.empty()) {
    out << YAML::Key << "overlays" << YAML::Value << YAML::BeginSeq;
    for (const Overlay& o : plan.overlays) out << path_from(plan_dir, o.file);
    out << YAML::EndSeq;
  }
  if (plan.pod) out << YAML::Key << "pod" << YAML::Value << path_from(plan_dir, plan.pod->file);

  out << YAML::Key << "fields" << YAML::Value << YAML::BeginSeq;
  for (const FieldPlan& f : plan.fields) {
    out << YAML::BeginMap << YAML::Key << "id" << YAML::Value << f.id;
    out << YAML::Key << "base_from_cam" << YAML::Value;
    emit_kuka(out, f.base_from_cam);
    if (!f.reference_points_in_part.empty()) {
      out << YAML::Key << "reference_points_mm" << YAML::Value << YAML::BeginSeq;
      for (const Eigen::Vector3d& p : f.reference_points_in_part) {
        out << YAML::Flow << YAML::BeginSeq << round_to(p.x(), 1e-3) << round_to(p.y(), 1e-3) << round_to(p.z(), 1e-3)
            << YAML::EndSeq;
      }
      out << YAML::EndSeq;
    }
    if (!f.reference_projectors.empty()) {
      out << YAML::Key << "reference_projectors" << YAML::Value << YAML::Flow << YAML::BeginSeq;
      for (const std::string& name : f.reference_projectors) out << name;
      out << YAML::EndSeq;
    }
    out << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::EndMap;
  write_yaml_atomically(file, out);
}

}  // namespace thermocell::config
