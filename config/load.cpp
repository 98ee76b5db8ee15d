#include "config/load.hpp"

#include <fmt/core.h>

#include <algorithm>

#include "config/keys.hpp"
#include "config/yaml_reader.hpp"

namespace thermocell::config {
namespace fs = std::filesystem;

projector::Dialect load_projector_dialect(const fs::path& file) { return read_file(file, dialect_keys()); }

LampRegisterMap load_lamp_registers(const fs::path& file) { return read_file(file, lamp_register_keys()); }

// Our own camera file; load_intrinsics() (camera_file.cpp) also reads OpenCV's layout.
CameraIntrinsics load_thermocell_intrinsics(const fs::path& file) { return read_file(file, camera_file_keys()); }

Rigid3d load_hand_eye(const fs::path& file) { return read_file(file, hand_eye_keys()).flange_from_cam; }

PlanConfig load_plan(const fs::path& file, const fs::path& relative_to) {
  PlanConfig plan;
  plan.file = fs::absolute(file).lexically_normal();
  plan = read_file(file, plan_keys(), std::move(plan), relative_to);
  plan.check();  // what a plan built in code must pass too; the reader has checked it already
  return plan;
}

SceneConfig load_scene(const fs::path& file) {
  SceneConfig scene;
  scene.file = fs::absolute(file).lexically_normal();
  scene = read_file(file, scene_keys(), std::move(scene));
  scene.check();
  return scene;
}

CellConfig load_cell(const fs::path& file) {
  CellConfig cell;
  cell.file = fs::absolute(file).lexically_normal();
  cell = read_file(file, cell_keys(), std::move(cell));
  cell.check();
  return cell;
}

std::vector<ProjectorConfig> load_cell_projectors(const fs::path& file) {
  const auto source = load_yaml(file);
  MapReader top(source, source->root, "");
  MapReader devices = top.map("devices");
  CellConfig cell;
  cell.file = fs::absolute(file).lexically_normal();
  for (const Key<CellConfig>& k : cell_keys()) {
    if (k.key == "devices.projectors") k.read(devices, "projectors", cell);
  }
  return cell.projectors;
}

}  // namespace thermocell::config
