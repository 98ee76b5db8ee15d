#include "config/load.hpp"

#include <boost/asio/ip/address.hpp>
#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <set>

#include "config/yaml_reader.hpp"

namespace thermocell::config {
namespace fs = std::filesystem;

namespace {

constexpr std::int64_t kMaxTimeoutMs = 600'000;
constexpr std::int64_t kMaxPort = 65535;
// ARCHITECTURE.md "The cell": lock-in at 0.01-1 Hz.
constexpr double kMinLockInHz = 0.01;
constexpr double kMaxLockInHz = 1.0;
// Fewer frames per period make the lock-in sums too coarse (issue 4 rejects < 10).
constexpr double kMinFramesPerPeriod = 10;

void expect_format(MapReader& top, std::string_view expected) {
  const std::string format = top.text("format");
  if (format != expected) {
    top.fail("format", "expected '" + std::string(expected) + "', got '" + format +
                           "' (is this the right kind of file?)");
  }
}

int to_int(std::int64_t v) { return static_cast<int>(v); }

Endpoint read_endpoint(MapReader& map, DeviceMode mode, std::string_view host_key = "host",
                       std::string_view port_key = "port") {
  Endpoint endpoint;
  endpoint.host = map.text(host_key);
  boost::system::error_code ec;
  const auto address = boost::asio::ip::make_address(endpoint.host, ec);
  if (ec) map.fail(host_key, "expected an IP address, got '" + endpoint.host + "'");
  if (mode == DeviceMode::Simulated && !address.is_loopback()) {
    map.fail(host_key, "a simulated device must be on loopback (127.0.0.0/8 or ::1), got '" + endpoint.host + "'");
  }
  endpoint.port = static_cast<std::uint16_t>(map.integer(port_key, 1, kMaxPort));
  return endpoint;
}

DeviceMode read_mode(MapReader& map) {
  return map.choice<DeviceMode>("mode", {{"simulated", DeviceMode::Simulated}, {"hardware", DeviceMode::Hardware}});
}

PartConfig read_part(MapReader part) {
  PartConfig config;
  const bool has_mesh = part.has("mesh");
  const bool has_surface = part.has("surface");
  if (has_mesh == has_surface) part.fail_here("expected exactly one of 'mesh' (a file) or 'surface' (a shape)");
  if (has_mesh) {
    config.kind = PartConfig::Kind::MeshFile;
    config.mesh_file = part.path("mesh", PathKind::File);
    std::string ext = config.mesh_file.extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
    if (ext != ".stl" && ext != ".ply") part.fail("mesh", "expected an .stl or .ply file, got '" + ext + "'");
  } else {
    MapReader surface = part.map("surface");
    config.kind = surface.choice<PartConfig::Kind>("kind", {{"flat_plate", PartConfig::Kind::FlatPlate},
                                                            {"cylinder_sector", PartConfig::Kind::CylinderSector},
                                                            {"dome_sector", PartConfig::Kind::DomeSector}});
    if (config.kind != PartConfig::Kind::FlatPlate) config.radius_mm = surface.real("radius_mm", 10, 1e5);
    config.length_mm = surface.real("length_mm", 1, 1e5);
    if (config.kind != PartConfig::Kind::DomeSector) config.width_mm = surface.real("width_mm", 1, 1e5);
    config.vertex_spacing_mm = surface.real("vertex_spacing_mm", 0.1, 1000);
    if (config.kind == PartConfig::Kind::CylinderSector && config.length_mm > 2 * std::numbers::pi * config.radius_mm) {
      surface.fail("length_mm", "arc length exceeds the circumference of the cylinder");
    }
    if (config.kind == PartConfig::Kind::DomeSector && config.length_mm > std::numbers::pi * config.radius_mm) {
      surface.fail("length_mm", "arc diameter exceeds a hemisphere of that radius");
    }
    surface.done();
  }
  part.done();
  return config;
}

modbus::Register read_register(MapReader registers, bool required_type_32 = false) {
  modbus::Register r;
  r.address = static_cast<std::uint16_t>(registers.integer("address", 0, 65535));
  r.type = registers.choice_or<modbus::ValueType>("type", modbus::ValueType::U16,
                                                  {{"u16", modbus::ValueType::U16}, {"s16", modbus::ValueType::S16},
                                                   {"u32", modbus::ValueType::U32}, {"s32", modbus::ValueType::S32},
                                                   {"f32", modbus::ValueType::F32}});
  if (required_type_32 && modbus::word_count(r.type) != 2) registers.fail("type", "expected a 32-bit type (u32, s32, f32)");
  r.scale = registers.real_or("scale", 1, -1e9, 1e9);
  if (r.scale == 0) registers.fail("scale", "must not be 0");
  r.offset = registers.real_or("offset", 0, -1e9, 1e9);
  registers.done();
  return r;
}

}  // namespace

projector::Dialect load_projector_dialect(const fs::path& file) {
  const auto source = load_yaml(file);
  MapReader top(source, source->root, "");
  expect_format(top, "thermocell-projector-dialect-v1");
  projector::Dialect d;
  d.name = top.text("name");
  top.text_or("comment", "");
  d.line_end = top.text_or("line_end", "\r\n");
  if (d.line_end.empty()) top.fail("line_end", "must not be empty");
  MapReader commands = top.map("commands");
  for (auto [key, slot] : std::initializer_list<std::pair<const char*, std::string*>>{
           {"hello", &d.hello}, {"alignment", &d.alignment}, {"circle", &d.circle}, {"cross", &d.cross},
           {"polyline_begin", &d.polyline_begin}, {"polyline_point", &d.polyline_point},
           {"polyline_end", &d.polyline_end}, {"blank", &d.blank}, {"status", &d.status}}) {
    *slot = commands.text(key);
    // Every placeholder must be one the driver fills.
    try {
      projector::format_command(*slot, {{"x", 0}, {"y", 0}, {"z", 0}, {"size", 0}, {"n", 0}});
    } catch (const std::invalid_argument& e) {
      commands.fail(key, e.what());
    }
  }
  commands.done();
  MapReader replies = top.map("replies");
  d.ok = replies.text("ok");
  d.error = replies.text("error");
  d.alignment_reply = replies.text("alignment");
  try {
    const projector::ReplyParser check(d);
  } catch (const std::invalid_argument& e) {
    replies.fail("ok", e.what());
  }
  replies.done();
  top.done();
  return d;
}

LampRegisterMap load_lamp_registers(const fs::path& file) {
  const auto source = load_yaml(file);
  MapReader top(source, source->root, "");
  expect_format(top, "thermocell-lamp-registers-v1");
  LampRegisterMap map;
  map.name = top.text("name");
  map.profile = top.choice<LampRegisterMap::Profile>(
      "profile", {{"setpoint", LampRegisterMap::Profile::Setpoint}, {"generator", LampRegisterMap::Profile::Generator}});
  map.word_order = top.choice_or<modbus::WordOrder>(
      "word_order", modbus::WordOrder::HighFirst,
      {{"high_first", modbus::WordOrder::HighFirst}, {"low_first", modbus::WordOrder::LowFirst}});
  MapReader registers = top.map("registers");
  map.power_setpoint = read_register(registers.map("power_setpoint"));
  map.power_actual = read_register(registers.map("power_actual"));
  map.status = read_register(registers.map("status"));
  map.watchdog_ms = read_register(registers.map("watchdog_ms"));
  const bool generator = map.profile == LampRegisterMap::Profile::Generator;
  for (const auto& [key, slot] : {std::pair{"frequency_hz", &map.frequency_hz}, std::pair{"amplitude_pct", &map.amplitude_pct},
                                  std::pair{"offset_pct", &map.offset_pct}, std::pair{"run", &map.run}}) {
    if (generator) {
      *slot = read_register(registers.map(key));
    } else if (registers.has(key)) {
      registers.fail(key, "only a generator profile has this register");
    }
  }
  registers.done();
  // Registers must not overlap: a write to one would change another.
  std::vector<std::pair<int, std::string>> used;
  const auto claim = [&](const modbus::Register& r, const std::string& name) {
    for (std::size_t w = 0; w < modbus::word_count(r.type); ++w) {
      for (const auto& [address, owner] : used) {
        if (address == r.address + static_cast<int>(w)) {
          top.fail("registers", "register " + std::to_string(address) + " is used by both " + owner + " and " + name);
        }
      }
      used.emplace_back(r.address + static_cast<int>(w), name);
    }
  };
  claim(map.power_setpoint, "power_setpoint");
  claim(map.power_actual, "power_actual");
  claim(map.status, "status");
  claim(map.watchdog_ms, "watchdog_ms");
  if (generator) {
    claim(*map.frequency_hz, "frequency_hz");
    claim(*map.amplitude_pct, "amplitude_pct");
    claim(*map.offset_pct, "offset_pct");
    claim(*map.run, "run");
  }
  MapReader bits = top.map("status_bits");
  map.on_bit = to_int(bits.integer("on", 0, 15));
  map.over_temperature_bit = to_int(bits.integer("over_temperature", 0, 15));
  map.device_fault_bit = to_int(bits.integer("device_fault", 0, 15));
  bits.done();
  top.text_or("comment", "");
  top.done();
  return map;
}

// Our own camera file; load_intrinsics() (camera_file.cpp) also reads OpenCV's layout.
CameraIntrinsics load_thermocell_intrinsics(const fs::path& file) {
  const auto source = load_yaml(file);
  MapReader top(source, source->root, "");
  expect_format(top, "thermocell-camera-v1");
  CameraIntrinsics k;
  k.width_px = to_int(top.integer("width_px", 1, 16384));
  k.height_px = to_int(top.integer("height_px", 1, 16384));
  k.fx = top.real("fx", 1, 1e6);
  k.fy = top.real("fy", 1, 1e6);
  k.cx = top.real("cx", 0, k.width_px);
  k.cy = top.real("cy", 0, k.height_px);
  k.skew = top.real_or("skew", 0, -1e3, 1e3);
  MapReader distortion = top.map("distortion");
  k.k1 = distortion.real("k1", -100, 100);
  k.k2 = distortion.real("k2", -1000, 1000);
  k.p1 = distortion.real("p1", -1, 1);
  k.p2 = distortion.real("p2", -1, 1);
  k.k3 = distortion.real("k3", -1e4, 1e4);
  distortion.done();
  top.real_or("reprojection_error_px", 0, 0, 100);  // documentation of the calibration run
  top.text_or("comment", "");
  top.done();
  return k;
}

Rigid3d load_hand_eye(const fs::path& file) {
  const auto source = load_yaml(file);
  MapReader top(source, source->root, "");
  expect_format(top, "thermocell-hand-eye-v1");
  const Rigid3d flange_from_cam = top.kuka_pose("flange_from_cam");
  top.real_or("standoff_mm", 0, 0, 1e4);
  top.text_or("comment", "");
  top.done();
  return flange_from_cam;
}

PlanConfig load_plan(const fs::path& file) {
  const auto source = load_yaml(file);
  MapReader top(source, source->root, "");
  expect_format(top, "thermocell-plan-v1");
  PlanConfig plan;
  plan.file = fs::absolute(file).lexically_normal();
  plan.name = top.text("name");
  plan.part = read_part(top.map("part"));

  MapReader material = top.map("material");
  plan.material = material.text("name");
  plan.diffusivity_mm2_s = material.real("diffusivity_mm2_s", 1e-3, 1e3);
  material.done();

  MapReader robot = top.map("robot");
  plan.robot.base_number = to_int(robot.integer("base", 0, 32));
  plan.robot.tool_number = to_int(robot.integer("tool", 0, 16));
  plan.robot.motion = robot.choice_or<RobotMotion::Kind>("motion", RobotMotion::Kind::Ptp,
                                                         {{"ptp", RobotMotion::Kind::Ptp}, {"lin", RobotMotion::Kind::Lin}});
  plan.robot.speed_pct = robot.real_or("speed_pct", 30, 1, 100);
  robot.done();

  plan.pose_method = top.choice<PoseMethod>(
      "pose_method", {{"pnp", PoseMethod::Pnp}, {"robot", PoseMethod::Robot}, {"hybrid", PoseMethod::Hybrid}});
  plan.field_order = top.choice_or<FieldOrder>("field_order", FieldOrder::AsPlanned,
                                               {{"as_planned", FieldOrder::AsPlanned}, {"spread", FieldOrder::Spread}});

  MapReader excitation = top.map("excitation");
  plan.excitation.offset_pct = excitation.real("offset_pct", 0, 100);
  plan.excitation.amplitude_pct = excitation.real("amplitude_pct", 0.1, 100);
  if (plan.excitation.amplitude_pct > plan.excitation.offset_pct) {
    excitation.fail("amplitude_pct", "must not exceed offset_pct (the lamps cannot go below 0 %)");
  }
  if (plan.excitation.amplitude_pct + plan.excitation.offset_pct > 100) {
    excitation.fail("amplitude_pct", "offset_pct + amplitude_pct must not exceed 100 %");
  }
  excitation.done();

  SequenceReader lockin = top.sequence("lockin");
  if (lockin.size() == 0) lockin.fail_here("expected at least one lock-in frequency");
  std::set<double> frequencies;
  for (std::size_t i = 0; i < lockin.size(); ++i) {
    MapReader step = lockin.map(i);
    LockInStep s;
    s.frequency_hz = step.real("frequency_hz", kMinLockInHz, kMaxLockInHz);
    s.transient_periods = to_int(step.integer("transient_periods", 0, 100));
    s.measurement_periods = to_int(step.integer("measurement_periods", 1, 100));
    s.frame_rate_hz = step.real("frame_rate_hz", 1, 1000);
    if (s.frame_rate_hz < kMinFramesPerPeriod * s.frequency_hz) {
      step.fail("frame_rate_hz", fmt::format("gives fewer than {} frames per period at {} Hz", kMinFramesPerPeriod, s.frequency_hz));
    }
    if (!frequencies.insert(s.frequency_hz).second) step.fail("frequency_hz", "appears twice in the plan");
    step.done();
    plan.lockin.push_back(s);
  }

  plan.frames_per_reference_point = to_int(top.integer_or("frames_per_reference_point", 4, 1, 100));

  SequenceReader fields = top.sequence("fields");
  if (fields.size() == 0) fields.fail_here("expected at least one field");
  // PnP needs four points at the least (EPnP/LHM); fewer is only allowed when the
  // robot alone gives the pose.
  const std::size_t min_points = plan.pose_method == PoseMethod::Robot ? 0 : 4;
  std::set<int> ids;
  for (std::size_t i = 0; i < fields.size(); ++i) {
    MapReader field = fields.map(i);
    FieldPlan f;
    f.id = to_int(field.integer("id", 1, 65535));
    if (!ids.insert(f.id).second) field.fail("id", "field id " + std::to_string(f.id) + " appears twice");
    f.base_from_cam = field.kuka_pose("base_from_cam");
    if (field.has("reference_points_mm") || min_points > 0) {
      SequenceReader points = field.sequence("reference_points_mm");
      for (std::size_t j = 0; j < points.size(); ++j) {
        const Eigen::Vector3d p = points.point3(j);
        for (const auto& q : f.reference_points_in_part) {
          if ((p - q).norm() < 1e-6) points.fail_at(j, "the same reference point is listed twice");
        }
        f.reference_points_in_part.push_back(p);
      }
      if (points.size() < min_points) {
        points.fail_here("pose_method " + std::string(to_string(plan.pose_method)) +
                         " needs at least 4 reference points per field, got " + std::to_string(points.size()));
      }
    }
    field.done();
    plan.fields.push_back(std::move(f));
  }
  top.text_or("comment", "");
  top.done();
  return plan;
}

SceneConfig load_scene(const fs::path& file) {
  const auto source = load_yaml(file);
  MapReader top(source, source->root, "");
  expect_format(top, "thermocell-scene-v1");
  SceneConfig scene;
  scene.file = fs::absolute(file).lexically_normal();
  scene.name = top.text("name");
  scene.seed = static_cast<std::uint64_t>(top.integer_or("seed", 1, 0, std::numeric_limits<std::int64_t>::max()));
  scene.part = read_part(top.map("part"));

  MapReader material = top.map("material");
  scene.material.name = material.text("name");
  scene.material.diffusivity_mm2_s = material.real("diffusivity_mm2_s", 1e-3, 1e3);
  scene.material.conductivity_w_mk = material.real("conductivity_w_mk", 1e-3, 1e3);
  scene.material.thickness_mm = material.real("thickness_mm", 0.1, 1000);
  scene.material.emissivity = material.real("emissivity", 0.01, 1);
  scene.material.in_plane_anisotropy = material.real_or("in_plane_anisotropy", 1, 0.01, 100);
  if (material.has("fibre_direction")) {
    const Eigen::Vector3d d = material.point3("fibre_direction");
    if (d.norm() < 1e-9) material.fail("fibre_direction", "must not be the zero vector");
    scene.material.fibre_direction_in_part = d.normalized();
  }
  material.done();

  SequenceReader defects = top.sequence("defects");
  std::set<std::string> defect_ids;
  for (std::size_t i = 0; i < defects.size(); ++i) {
    MapReader d = defects.map(i);
    PlantedDefect defect;
    defect.id = d.text("id");
    if (!defect_ids.insert(defect.id).second) d.fail("id", "defect id '" + defect.id + "' appears twice");
    defect.shape = d.choice<PlantedDefect::Shape>(
        "shape", {{"circle", PlantedDefect::Shape::Circle}, {"square", PlantedDefect::Shape::Square}});
    defect.size_mm = d.real("size_mm", 0.1, 1000);
    defect.center_in_part = d.point3("center_mm");
    defect.depth_mm = d.real("depth_mm", 0.01, 1000);
    if (defect.depth_mm >= scene.material.thickness_mm) {
      d.fail("depth_mm", fmt::format("must be less than the material thickness ({} mm)", scene.material.thickness_mm));
    }
    defect.kind = d.choice<PlantedDefect::Kind>("kind", {{"air_gap", PlantedDefect::Kind::AirGap},
                                                         {"ptfe_film", PlantedDefect::Kind::PtfeFilm},
                                                         {"aluminium_foil", PlantedDefect::Kind::AluminiumFoil}});
    d.done();
    scene.defects.push_back(defect);
  }

  if (auto robot = top.map_if_present("robot_error")) {
    scene.robot_error.position_error_min_mm = robot->real("position_error_min_mm", 0, 100);
    scene.robot_error.position_error_max_mm = robot->real("position_error_max_mm", 0, 100);
    if (scene.robot_error.position_error_max_mm < scene.robot_error.position_error_min_mm) {
      robot->fail("position_error_max_mm", "must not be below position_error_min_mm");
    }
    scene.robot_error.orientation_error_deg = robot->real("orientation_error_deg", 0, 10);
    scene.robot_error.thermal_drift_mm_per_h = robot->real_or("thermal_drift_mm_per_h", 0.25, 0, 100);
    robot->done();
  }
  if (auto robot = top.map_if_present("robot")) {
    RobotSimulation& r = scene.robot;
    r.max_speed_mm_s = robot->real_or("max_speed_mm_s", 2000, 1, 10000);
    r.max_accel_mm_s2 = robot->real_or("max_accel_mm_s2", 2000, 1, 100000);
    r.max_rotation_deg_s = robot->real_or("max_rotation_deg_s", 120, 1, 1000);
    r.rsi_timeout_packets = to_int(robot->integer_or("rsi_timeout_packets", 100, 1, 100000));
    r.rsi_reply_window_ms = robot->real_or("rsi_reply_window_ms", 0, 0, 100);
    if (auto faults = robot->map_if_present("faults")) {
      RobotFaults& f = r.faults;
      f.rsi_drop_every = to_int(faults->integer_or("rsi_drop_every", 0, 0, 1'000'000));
      f.rsi_garble_every = to_int(faults->integer_or("rsi_garble_every", 0, 0, 1'000'000));
      f.rsi_late_every = to_int(faults->integer_or("rsi_late_every", 0, 0, 1'000'000));
      f.rsi_late_ms = faults->real_or("rsi_late_ms", 0, 0, 1000);
      f.refuse_move = to_int(faults->integer_or("refuse_move", 0, 0, 1'000'000));
      f.disconnect_in_move = to_int(faults->integer_or("disconnect_in_move", 0, 0, 1'000'000));
      f.estop_in_move = to_int(faults->integer_or("estop_in_move", 0, 0, 1'000'000));
      f.creep_mm_s = faults->real_or("creep_mm_s", 0, 0, 100);
      faults->done();
    }
    robot->done();
  }

  MapReader camera = top.map("camera");
  scene.camera.intrinsics_file = camera.path("intrinsics", PathKind::File);
  scene.camera.true_intrinsics = load_intrinsics(scene.camera.intrinsics_file);
  scene.camera.calibration_error = camera.kuka_pose_or("calibration_error", Rigid3d());
  scene.camera.netd_mk = camera.real("netd_mk", 1, 1000);
  scene.camera.bits = to_int(camera.integer_or("bits", 14, 8, 16));
  scene.camera.counts_per_kelvin = camera.real("counts_per_kelvin", 1, 1e5);
  scene.camera.ambient_k = camera.real_or("ambient_k", 295.15, 200, 400);
  camera.done();

  MapReader lamps = top.map("lamps");
  scene.lamps.irradiance_w_m2 = lamps.real("irradiance_w_m2", 1, 1e6);
  scene.lamps.time_constant_s = lamps.real("time_constant_s", 0, 60);
  scene.lamps.edge_falloff = lamps.real_or("edge_falloff", 0.25, 0, 0.9);
  lamps.done();
  if (auto projector = top.map_if_present("projector")) {
    scene.projector.alignment_residual_mm = projector->real_or("alignment_residual_mm", 0.2, 0, 10);
    scene.projector.spot_delta_k = projector->real_or("spot_delta_k", 2.0, 0.01, 100);
    projector->done();
  }

  top.text_or("comment", "");
  top.done();
  return scene;
}

CellConfig load_cell(const fs::path& file) {
  const auto source = load_yaml(file);
  MapReader top(source, source->root, "");
  expect_format(top, "thermocell-cell-v1");
  CellConfig cell;
  cell.file = fs::absolute(file).lexically_normal();
  cell.name = top.text("name");

  MapReader devices = top.map("devices");
  {
    MapReader robot = devices.map("robot");
    auto& r = cell.robot;
    r.mode = read_mode(robot);
    MapReader eki = robot.map("eki");
    r.eki_role = eki.choice_or<RobotLinkConfig::EkiRole>(
        "role", RobotLinkConfig::EkiRole::Client,
        {{"client", RobotLinkConfig::EkiRole::Client}, {"server", RobotLinkConfig::EkiRole::Server}});
    r.eki = read_endpoint(eki, r.mode);
    r.eki_connect_timeout_ms = to_int(eki.integer_or("connect_timeout_ms", 3000, 10, kMaxTimeoutMs));
    r.eki_heartbeat_ms = to_int(eki.integer_or("heartbeat_ms", 1000, 10, kMaxTimeoutMs));
    r.eki_max_in_flight = to_int(eki.integer_or("max_in_flight", 1, 1, 16));
    r.move_deadline_margin_s = eki.real_or("move_deadline_margin_s", 10, 0, 600);
    r.speed_at_100pct_mm_s = eki.real_or("speed_at_100pct_mm_s", 2000, 1, 10000);
    r.rotation_at_100pct_deg_s = eki.real_or("rotation_at_100pct_deg_s", 120, 1, 1000);
    eki.done();
    MapReader rsi = robot.map("rsi");
    r.rsi = read_endpoint(rsi, r.mode);
    r.rsi_cycle_ms = to_int(rsi.integer_or("cycle_ms", 4, 4, 12));
    if (r.rsi_cycle_ms != 4 && r.rsi_cycle_ms != 12) {
      rsi.fail("cycle_ms", "expected 4 (IPO_FAST) or 12 (IPO), got " + std::to_string(r.rsi_cycle_ms));
    }
    r.rsi_sensor_type = rsi.text_or("sensor_type", "ImFree");
    if (r.rsi_sensor_type.empty() || r.rsi_sensor_type.size() > 31 ||
        r.rsi_sensor_type.find_first_of("\"<>&' ") != std::string::npos) {
      rsi.fail("sensor_type", "expected 1-31 characters without quotes, spaces or markup");
    }
    r.rsi_max_correction_mm = rsi.real_or("max_correction_mm", 0.5, 0, RobotLinkConfig::kPosCorrLimitMm);
    r.rsi_max_correction_deg = rsi.real_or("max_correction_deg", 0.05, 0, RobotLinkConfig::kPosCorrLimitDeg);
    r.rsi_late_reply_us = to_int(rsi.integer_or("late_reply_us", 1000, 50, r.rsi_cycle_ms * 1000));
    r.rsi_silence_ms = to_int(rsi.integer_or("silence_ms", 100, 3 * r.rsi_cycle_ms, 10000));
    rsi.done();
    r.standstill_tolerance_mm = robot.real_or("standstill_tolerance_mm", 0.05, 0.001, 10);
    r.standstill_tolerance_deg = robot.real_or("standstill_tolerance_deg", 0.01, 0.0001, 1);
    robot.done();
  }
  {
    MapReader lamps = devices.map("lamps");
    auto& l = cell.lamps;
    l.mode = read_mode(lamps);
    l.endpoint = read_endpoint(lamps, l.mode);
    l.unit_id = to_int(lamps.integer_or("unit_id", 1, 0, 247));
    l.profile = lamps.choice<LampsConfig::Profile>(
        "profile", {{"setpoint", LampsConfig::Profile::Setpoint}, {"generator", LampsConfig::Profile::Generator}});
    l.register_map_file = lamps.path("register_map", PathKind::File);
    l.register_map = load_lamp_registers(l.register_map_file);
    const bool generator_map = l.register_map.profile == LampRegisterMap::Profile::Generator;
    if (generator_map != (l.profile == LampsConfig::Profile::Generator)) {
      lamps.fail("register_map", "'" + l.register_map.name + "' is a " + (generator_map ? "generator" : "setpoint") +
                                     " register map, but profile is " + std::string(to_string(l.profile)));
    }
    l.response_timeout_ms = to_int(lamps.integer_or("response_timeout_ms", 200, 10, 10'000));
    l.watchdog_ms = to_int(lamps.integer_or("watchdog_ms", 1000, 50, 60'000));
    l.max_on_time_s = lamps.real_or("max_on_time_s", 1800, 1, 86'400);
    l.setpoint_rate_hz = lamps.real_or("setpoint_rate_hz", 50, 1, 1000);
    if (l.watchdog_ms <= l.response_timeout_ms) {
      lamps.fail("watchdog_ms", "must be longer than response_timeout_ms, or one slow reply trips the lamps");
    }
    lamps.done();
  }
  {
    MapReader projector = devices.map("projector");
    auto& p = cell.projector;
    p.mode = read_mode(projector);
    p.endpoint = read_endpoint(projector, p.mode);
    p.timeout_ms = to_int(projector.integer_or("timeout_ms", 2000, 10, kMaxTimeoutMs));
    p.max_alignment_residual_mm = projector.real_or("max_alignment_residual_mm", 0.4, 0.001, 10);
    p.mark = projector.choice_or<ProjectorConfig::Mark>(
        "mark", ProjectorConfig::Mark::Circle,
        {{"circle", ProjectorConfig::Mark::Circle}, {"cross", ProjectorConfig::Mark::Cross}});
    p.mark_size_mm = projector.real_or("mark_size_mm", 2, 0.1, 100);
    p.dialect_file = projector.path("dialect", PathKind::File);
    p.dialect = load_projector_dialect(p.dialect_file);
    projector.done();
  }
  {
    MapReader camera = devices.map("camera");
    auto& c = cell.camera;
    c.mode = read_mode(camera);
    c.device = c.mode == DeviceMode::Hardware ? camera.text("device") : camera.text_or("device", "");
    c.buffer_count = to_int(camera.integer_or("buffer_count", 32, 4, 1024));
    c.packet_size_bytes = to_int(camera.integer_or("packet_size_bytes", 0, 0, 9000));
    if (c.packet_size_bytes != 0 && c.packet_size_bytes < 576) {
      camera.fail("packet_size_bytes", "expected 0 (negotiate) or 576-9000");
    }
    c.frame_timeout_ms = to_int(camera.integer_or("frame_timeout_ms", 1000, 10, kMaxTimeoutMs));
    c.discovery = camera.boolean_or("discovery", false);
    c.packet_resend = camera.boolean_or("packet_resend", true);
    c.socket_buffer_bytes = to_int(camera.integer_or("socket_buffer_bytes", 8 * 1024 * 1024, 256 * 1024, 256 * 1024 * 1024));
    if (camera.has("features")) {
      SequenceReader features = camera.sequence("features");
      for (std::size_t i = 0; i < features.size(); ++i) {
        MapReader feature = features.map(i);
        c.features.emplace_back(feature.text("name"), feature.text("value"));
        feature.done();
      }
    }
    camera.done();
  }
  {
    MapReader plc = devices.map("plc");
    auto& p = cell.plc;
    p.mode = read_mode(plc);
    p.listen = read_endpoint(plc, p.mode);
    p.unit_id = to_int(plc.integer_or("unit_id", 1, 0, 247));
    p.heartbeat_timeout_ms = to_int(plc.integer_or("heartbeat_timeout_ms", 1500, 50, 60'000));
    SequenceReader clients = plc.sequence("allowed_clients");
    if (clients.size() == 0) clients.fail_here("expected at least one client address (the PLC)");
    for (std::size_t i = 0; i < clients.size(); ++i) {
      const std::string client = clients.text(i);
      boost::system::error_code ec;
      boost::asio::ip::make_address(client, ec);
      if (ec) clients.fail_at(i, "expected an IP address, got '" + client + "'");
      p.allowed_clients.push_back(client);
    }
    plc.done();
  }
  devices.done();

  MapReader calibration = top.map("calibration");
  cell.calibration.intrinsics_file = calibration.path("intrinsics", PathKind::File);
  cell.calibration.intrinsics = load_intrinsics(cell.calibration.intrinsics_file);
  cell.calibration.hand_eye_file = calibration.path("hand_eye", PathKind::File);
  cell.calibration.flange_from_cam = load_hand_eye(cell.calibration.hand_eye_file);
  calibration.done();

  MapReader storage = top.map("storage");
  cell.storage.jobs_root = storage.path("jobs_root", PathKind::Any);
  cell.storage.min_free_gb = storage.real_or("min_free_gb", 2, 0, 1e6);
  storage.done();

  if (auto logging = top.map_if_present("logging")) {
    cell.logging.level = logging->choice_or<spdlog::level::level_enum>(
        "level", spdlog::level::info,
        {{"trace", spdlog::level::trace}, {"debug", spdlog::level::debug}, {"info", spdlog::level::info},
         {"warn", spdlog::level::warn}, {"error", spdlog::level::err}, {"critical", spdlog::level::critical},
         {"off", spdlog::level::off}});
    cell.logging.file = logging->path_or("file", {});
    cell.logging.max_file_mb = to_int(logging->integer_or("max_file_mb", 20, 1, 10'000));
    cell.logging.max_files = to_int(logging->integer_or("max_files", 5, 1, 1000));
    logging->done();
  }

  if (auto realtime = top.map_if_present("realtime")) {
    auto& rt = cell.realtime;
    rt.policy = realtime->choice_or<RealtimeConfig::Policy>(
        "policy", RealtimeConfig::Policy::BestEffort,
        {{"off", RealtimeConfig::Policy::Off}, {"best_effort", RealtimeConfig::Policy::BestEffort},
         {"enforce", RealtimeConfig::Policy::Enforce}});
    rt.rsi_priority = to_int(realtime->integer_or("rsi_priority", 80, 1, 99));
    rt.rsi_cpu = to_int(realtime->integer_or("rsi_cpu", -1, -1, 1023));
    rt.lock_memory = realtime->boolean_or("lock_memory", true);
    realtime->done();
  }

  if (auto clock = top.map_if_present("clock")) {
    cell.clock.kind = clock->choice_or<ClockConfig::Kind>(
        "kind", ClockConfig::Kind::Steady, {{"steady", ClockConfig::Kind::Steady}, {"scaled", ClockConfig::Kind::Scaled}});
    cell.clock.scale = cell.clock.kind == ClockConfig::Kind::Scaled ? clock->real("scale", 1, 10'000)
                                                                    : clock->real_or("scale", 1, 1, 1);
    // Compressed time would make the lamps and the robot run off their real timing.
    if (cell.clock.kind == ClockConfig::Kind::Scaled && !cell.all_simulated()) {
      clock->fail("kind", "a scaled clock needs every device simulated");
    }
    clock->done();
  }

  SequenceReader plans = top.sequence("plans");
  if (plans.size() == 0) plans.fail_here("expected at least one plan");
  std::set<int> numbers;
  for (std::size_t i = 0; i < plans.size(); ++i) {
    MapReader entry = plans.map(i);
    PlanEntry plan;
    plan.number = to_int(entry.integer("number", 1, 65535));  // one PLC register
    if (!numbers.insert(plan.number).second) {
      entry.fail("number", "plan number " + std::to_string(plan.number) + " appears twice");
    }
    plan.plan = load_plan(entry.path("file", PathKind::File));
    entry.done();
    cell.plans.push_back(std::move(plan));
  }

  if (auto simulation = top.map_if_present("simulation")) {
    cell.scene = load_scene(simulation->path("scene", PathKind::File));
    simulation->done();
  }
  if (cell.any_simulated() && !cell.scene) {
    top.fail("simulation", "a simulated device needs a scene: add simulation.scene");
  }
  top.text_or("comment", "");
  top.done();
  return cell;
}

}  // namespace thermocell::config
