#include "config/load.hpp"

#include <fmt/core.h>

#include <algorithm>

#include "config/keys.hpp"
#include "config/yaml_reader.hpp"

namespace thermocell::config {
namespace fs = std::filesystem;

projector::Dialect load_projector_dialect(const fs::path& file) {
  const auto source = load_yaml(file);
  MapReader top(source, source->root, "");
  projector::Dialect d;
  read_keys(top, dialect_keys(), d);
  return d;
}

LampRegisterMap load_lamp_registers(const fs::path& file) {
  const auto source = load_yaml(file);
  MapReader top(source, source->root, "");
  LampRegisterMap map;
  read_keys(top, lamp_register_keys(), map);
  return map;
}

// Our own camera file; load_intrinsics() (camera_file.cpp) also reads OpenCV's layout.
CameraIntrinsics load_thermocell_intrinsics(const fs::path& file) {
  const auto source = load_yaml(file);
  MapReader top(source, source->root, "");
  CameraIntrinsics k;
  read_keys(top, camera_file_keys(), k);
  return k;
}

Rigid3d load_hand_eye(const fs::path& file) {
  const auto source = load_yaml(file);
  MapReader top(source, source->root, "");
  HandEyeFile h;
  read_keys(top, hand_eye_keys(), h);
  return h.flange_from_cam;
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
