#include "config/load.hpp"

#include <fmt/core.h>

#include <algorithm>

#include "config/keys.hpp"
#include "config/yaml_reader.hpp"

namespace thermocell::config {
namespace fs = std::filesystem;

namespace {

void expect_format(MapReader& top, std::string_view expected) {
  const std::string format = top.text("format");
  if (format != expected) {
    top.fail("format", "expected '" + std::string(expected) + "', got '" + format +
                           "' (is this the right kind of file?)");
  }
}

int to_int(std::int64_t v) { return static_cast<int>(v); }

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
  PlanConfig plan;
  plan.file = fs::absolute(file).lexically_normal();
  read_keys(top, plan_keys(), plan);
  return plan;
}

SceneConfig load_scene(const fs::path& file) {
  const auto source = load_yaml(file);
  MapReader top(source, source->root, "");
  SceneConfig scene;
  scene.file = fs::absolute(file).lexically_normal();
  read_keys(top, scene_keys(), scene);
  return scene;
}

CellConfig load_cell(const fs::path& file) {
  const auto source = load_yaml(file);
  MapReader top(source, source->root, "");
  CellConfig cell;
  cell.file = fs::absolute(file).lexically_normal();
  read_keys(top, cell_keys(), cell);
  return cell;
}

}  // namespace thermocell::config
