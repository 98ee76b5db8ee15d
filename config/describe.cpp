#include <yaml-cpp/yaml.h>

#include "config/load.hpp"
#include "reconstruction/frames.hpp"
#include "reconstruction/thermal.hpp"

namespace thermocell::config {
namespace {

YAML::Emitter& operator<<(YAML::Emitter& out, std::string_view s) { return out << std::string(s); }

void emit_pose(YAML::Emitter& out, const char* key, const Rigid3d& pose) {
  const KukaPose k = to_kuka(pose);
  out << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginSeq << k.x_mm << k.y_mm << k.z_mm << k.a_deg
      << k.b_deg << k.c_deg << YAML::EndSeq;
}

void emit_part(YAML::Emitter& out, const PartConfig& part) {
  out << YAML::Key << "part" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "kind" << YAML::Value << to_string(part.kind);
  if (part.kind == PartConfig::Kind::MeshFile) {
    out << YAML::Key << "mesh" << YAML::Value << part.mesh_file.string();
  } else {
    if (part.kind != PartConfig::Kind::FlatPlate) out << YAML::Key << "radius_mm" << YAML::Value << part.radius_mm;
    out << YAML::Key << "length_mm" << YAML::Value << part.length_mm;
    if (part.kind != PartConfig::Kind::DomeSector) out << YAML::Key << "width_mm" << YAML::Value << part.width_mm;
    out << YAML::Key << "vertex_spacing_mm" << YAML::Value << part.vertex_spacing_mm;
  }
  out << YAML::EndMap;
}

void emit_plan(YAML::Emitter& out, const PlanConfig& plan) {
  out << YAML::BeginMap;
  out << YAML::Key << "file" << YAML::Value << plan.file.string();
  out << YAML::Key << "name" << YAML::Value << plan.name;
  emit_part(out, plan.part);
  out << YAML::Key << "material" << YAML::Value << plan.material;
  out << YAML::Key << "diffusivity_mm2_s" << YAML::Value << plan.diffusivity_mm2_s;
  out << YAML::Key << "pose_method" << YAML::Value << to_string(plan.pose_method);
  out << YAML::Key << "field_order" << YAML::Value << to_string(plan.field_order);
  out << YAML::Key << "robot" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "base" << YAML::Value << plan.robot.base_number;
  out << YAML::Key << "tool" << YAML::Value << plan.robot.tool_number;
  out << YAML::Key << "motion" << YAML::Value << to_string(plan.robot.motion);
  out << YAML::Key << "speed_pct" << YAML::Value << plan.robot.speed_pct;
  out << YAML::EndMap;
  out << YAML::Key << "excitation" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key << "offset_pct"
      << YAML::Value << plan.excitation.offset_pct << YAML::Key << "amplitude_pct" << YAML::Value
      << plan.excitation.amplitude_pct << YAML::EndMap;
  out << YAML::Key << "lockin" << YAML::Value << YAML::BeginSeq;
  for (const auto& step : plan.lockin) {
    out << YAML::Flow << YAML::BeginMap;
    out << YAML::Key << "frequency_hz" << YAML::Value << step.frequency_hz;
    out << YAML::Key << "transient_periods" << YAML::Value << step.transient_periods;
    out << YAML::Key << "measurement_periods" << YAML::Value << step.measurement_periods;
    out << YAML::Key << "frame_rate_hz" << YAML::Value << step.frame_rate_hz;
    out << YAML::Key << "duration_s" << YAML::Value
        << (step.transient_periods + step.measurement_periods) / step.frequency_hz;
    out << YAML::Key << "diffusion_length_mm" << YAML::Value
        << thermal_diffusion_length_mm(plan.diffusivity_mm2_s, step.frequency_hz);
    out << YAML::Key << "phase_depth_mm" << YAML::Value << phase_depth_mm(plan.diffusivity_mm2_s, step.frequency_hz);
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::Key << "frames_per_reference_point" << YAML::Value << plan.frames_per_reference_point;
  std::size_t points = 0;
  for (const auto& f : plan.fields) points += f.reference_points_in_part.size();
  out << YAML::Key << "fields" << YAML::Value << plan.fields.size();
  out << YAML::Key << "reference_points" << YAML::Value << points;
  out << YAML::EndMap;
}

void emit_intrinsics(YAML::Emitter& out, const CameraIntrinsics& k) {
  out << YAML::Flow << YAML::BeginMap;
  out << YAML::Key << "width_px" << YAML::Value << k.width_px << YAML::Key << "height_px" << YAML::Value
      << k.height_px;
  out << YAML::Key << "fx" << YAML::Value << k.fx << YAML::Key << "fy" << YAML::Value << k.fy;
  out << YAML::Key << "cx" << YAML::Value << k.cx << YAML::Key << "cy" << YAML::Value << k.cy;
  out << YAML::Key << "skew" << YAML::Value << k.skew;
  out << YAML::Key << "distortion" << YAML::Value << YAML::Flow << YAML::BeginSeq << k.k1 << k.k2 << k.p1 << k.p2
      << k.k3 << YAML::EndSeq;
  out << YAML::EndMap;
}

void emit_device_head(YAML::Emitter& out, const char* name, DeviceMode mode) {
  out << YAML::Key << name << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "mode" << YAML::Value << to_string(mode);
}

}  // namespace

std::string describe(const CellConfig& cell) {
  YAML::Emitter out;
  out.SetDoublePrecision(9);
  out << YAML::BeginMap;
  out << YAML::Key << "file" << YAML::Value << cell.file.string();
  out << YAML::Key << "name" << YAML::Value << cell.name;

  out << YAML::Key << "devices" << YAML::Value << YAML::BeginMap;
  const auto& r = cell.robot;
  emit_device_head(out, "robot", r.mode);
  out << YAML::Key << "eki" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key << "role" << YAML::Value
      << to_string(r.eki_role) << YAML::Key << "endpoint" << YAML::Value << r.eki.to_string() << YAML::Key
      << "connect_timeout_ms" << YAML::Value << r.eki_connect_timeout_ms << YAML::Key << "heartbeat_ms"
      << YAML::Value << r.eki_heartbeat_ms << YAML::Key << "max_in_flight" << YAML::Value << r.eki_max_in_flight
      << YAML::Key << "move_deadline_margin_s" << YAML::Value << r.move_deadline_margin_s << YAML::EndMap;
  out << YAML::Key << "rsi" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key << "endpoint"
      << YAML::Value << r.rsi.to_string() << YAML::Key << "cycle_ms" << YAML::Value << r.rsi_cycle_ms << YAML::Key
      << "sensor_type" << YAML::Value << r.rsi_sensor_type << YAML::EndMap;
  out << YAML::Key << "standstill_tolerance_mm" << YAML::Value << r.standstill_tolerance_mm;
  out << YAML::Key << "standstill_tolerance_deg" << YAML::Value << r.standstill_tolerance_deg;
  out << YAML::EndMap;

  const auto& l = cell.lamps;
  emit_device_head(out, "lamps", l.mode);
  out << YAML::Key << "endpoint" << YAML::Value << l.endpoint.to_string();
  out << YAML::Key << "unit_id" << YAML::Value << l.unit_id;
  out << YAML::Key << "profile" << YAML::Value << to_string(l.profile);
  out << YAML::Key << "register_map" << YAML::Value << l.register_map_file.string();
  out << YAML::Key << "response_timeout_ms" << YAML::Value << l.response_timeout_ms;
  out << YAML::Key << "watchdog_ms" << YAML::Value << l.watchdog_ms;
  out << YAML::Key << "max_on_time_s" << YAML::Value << l.max_on_time_s;
  out << YAML::Key << "setpoint_rate_hz" << YAML::Value << l.setpoint_rate_hz;
  out << YAML::EndMap;

  const auto& p = cell.projector;
  emit_device_head(out, "projector", p.mode);
  out << YAML::Key << "endpoint" << YAML::Value << p.endpoint.to_string();
  out << YAML::Key << "timeout_ms" << YAML::Value << p.timeout_ms;
  out << YAML::Key << "max_alignment_residual_mm" << YAML::Value << p.max_alignment_residual_mm;
  out << YAML::Key << "mark" << YAML::Value << to_string(p.mark);
  out << YAML::Key << "mark_size_mm" << YAML::Value << p.mark_size_mm;
  out << YAML::EndMap;

  const auto& c = cell.camera;
  emit_device_head(out, "camera", c.mode);
  out << YAML::Key << "device" << YAML::Value << c.device;
  out << YAML::Key << "buffer_count" << YAML::Value << c.buffer_count;
  out << YAML::Key << "packet_size_bytes" << YAML::Value << c.packet_size_bytes;
  out << YAML::Key << "frame_timeout_ms" << YAML::Value << c.frame_timeout_ms;
  out << YAML::Key << "features" << YAML::Value << YAML::BeginSeq;
  for (const auto& [name, value] : c.features) {
    out << YAML::Flow << YAML::BeginMap << YAML::Key << "name" << YAML::Value << name << YAML::Key << "value"
        << YAML::Value << value << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::EndMap;

  const auto& plc = cell.plc;
  emit_device_head(out, "plc", plc.mode);
  out << YAML::Key << "listen" << YAML::Value << plc.listen.to_string();
  out << YAML::Key << "unit_id" << YAML::Value << plc.unit_id;
  out << YAML::Key << "heartbeat_timeout_ms" << YAML::Value << plc.heartbeat_timeout_ms;
  out << YAML::Key << "allowed_clients" << YAML::Value << YAML::Flow << plc.allowed_clients;
  out << YAML::EndMap;
  out << YAML::EndMap;  // devices

  out << YAML::Key << "calibration" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "intrinsics_file" << YAML::Value << cell.calibration.intrinsics_file.string();
  out << YAML::Key << "intrinsics" << YAML::Value;
  emit_intrinsics(out, cell.calibration.intrinsics);
  out << YAML::Key << "hand_eye_file" << YAML::Value << cell.calibration.hand_eye_file.string();
  emit_pose(out, "flange_from_cam", cell.calibration.flange_from_cam);
  out << YAML::EndMap;

  out << YAML::Key << "storage" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "jobs_root" << YAML::Value << cell.storage.jobs_root.string();
  out << YAML::Key << "min_free_gb" << YAML::Value << cell.storage.min_free_gb;
  out << YAML::EndMap;

  out << YAML::Key << "logging" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "level" << YAML::Value
      << std::string(spdlog::level::to_string_view(cell.logging.level).data());
  out << YAML::Key << "file" << YAML::Value << cell.logging.file.string();
  out << YAML::Key << "max_file_mb" << YAML::Value << cell.logging.max_file_mb;
  out << YAML::Key << "max_files" << YAML::Value << cell.logging.max_files;
  out << YAML::EndMap;

  out << YAML::Key << "realtime" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key << "policy"
      << YAML::Value << to_string(cell.realtime.policy) << YAML::Key << "rsi_priority" << YAML::Value
      << cell.realtime.rsi_priority << YAML::Key << "rsi_cpu" << YAML::Value << cell.realtime.rsi_cpu
      << YAML::Key << "lock_memory" << YAML::Value << cell.realtime.lock_memory << YAML::EndMap;
  out << YAML::Key << "clock" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key << "kind" << YAML::Value
      << to_string(cell.clock.kind) << YAML::Key << "scale" << YAML::Value << cell.clock.scale << YAML::EndMap;

  out << YAML::Key << "plans" << YAML::Value << YAML::BeginSeq;
  for (const auto& entry : cell.plans) {
    out << YAML::BeginMap << YAML::Key << "number" << YAML::Value << entry.number << YAML::Key << "plan"
        << YAML::Value;
    emit_plan(out, entry.plan);
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;

  if (cell.scene) {
    const SceneConfig& s = *cell.scene;
    out << YAML::Key << "scene" << YAML::Value << YAML::BeginMap;
    out << YAML::Key << "file" << YAML::Value << s.file.string();
    out << YAML::Key << "name" << YAML::Value << s.name;
    out << YAML::Key << "seed" << YAML::Value << s.seed;
    emit_part(out, s.part);
    out << YAML::Key << "material" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key << "name"
        << YAML::Value << s.material.name << YAML::Key << "diffusivity_mm2_s" << YAML::Value
        << s.material.diffusivity_mm2_s << YAML::Key << "thickness_mm" << YAML::Value << s.material.thickness_mm
        << YAML::EndMap;
    out << YAML::Key << "defects" << YAML::Value << YAML::BeginSeq;
    for (const auto& d : s.defects) {
      out << YAML::Flow << YAML::BeginMap << YAML::Key << "id" << YAML::Value << d.id << YAML::Key << "shape"
          << YAML::Value << to_string(d.shape) << YAML::Key << "size_mm" << YAML::Value << d.size_mm << YAML::Key
          << "depth_mm" << YAML::Value << d.depth_mm << YAML::Key << "kind" << YAML::Value << to_string(d.kind)
          << YAML::EndMap;
    }
    out << YAML::EndSeq;
    out << YAML::Key << "camera_intrinsics" << YAML::Value;
    emit_intrinsics(out, s.camera.true_intrinsics);
    out << YAML::Key << "netd_mk" << YAML::Value << s.camera.netd_mk;
    out << YAML::EndMap;
  }
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

}  // namespace thermocell::config
