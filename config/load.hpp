#pragma once

#include <filesystem>
#include <string>

#include "config/cell.hpp"
#include "config/plan.hpp"
#include "config/scene.hpp"
#include "reconstruction/camera/camera.hpp"
#include "reconstruction/geometry/rigid.hpp"

// The one place where YAML becomes configuration. Every loader checks every value
// and throws ConfigError ("FILE:LINE:COLUMN: KEY: PROBLEM") on the first bad one;
// nothing starts on a half-valid configuration. Keys are documented in config/README.md.
namespace thermocell::config {

// The cell, with every plan and the scene it names, and the calibration files.
CellConfig load_cell(const std::filesystem::path& file);
// `relative_to`: the folder the plan's relative paths (mesh, overlays) are named
// from when not its own: a job's verbatim copy of a plan, whose original's they are.
// Only a cell's `devices.projectors`, as load_cell() reads them, for thermocell-plan
// (the cell's other keys and its plans, the one being written among them, are not read).
std::vector<ProjectorConfig> load_cell_projectors(const std::filesystem::path& file);
PlanConfig load_plan(const std::filesystem::path& file, const std::filesystem::path& relative_to = {});
SceneConfig load_scene(const std::filesystem::path& file);
// Our camera file (format: thermocell-camera-v1), or OpenCV's FileStorage layout
// (camera_matrix, distortion_coefficients, image_width, image_height), as written by
// OpenCV's calibration sample and many calibration tools.
CameraIntrinsics load_intrinsics(const std::filesystem::path& file);
// Writes a camera file atomically (temporary name, then rename).
void save_intrinsics(const std::filesystem::path& file, const CameraIntrinsics& camera, double reprojection_error_px,
                     const std::string& comment);
Rigid3d load_hand_eye(const std::filesystem::path& file);
LampRegisterMap load_lamp_registers(const std::filesystem::path& file);
projector::Dialect load_projector_dialect(const std::filesystem::path& file);
// Writes a plan atomically in the layout load_plan() reads; a mesh file is named
// relative to the plan's folder.
void save_plan(const std::filesystem::path& file, const PlanConfig& plan, const std::string& comment);
void save_hand_eye(const std::filesystem::path& file, const Rigid3d& flange_from_cam, double standoff_mm,
                   const std::string& comment);

// The resolved configuration as YAML: absolute paths, defaults filled in, and
// derived figures (thermal depth of each frequency), for --check-config.
std::string describe(const CellConfig& cell);

}  // namespace thermocell::config
