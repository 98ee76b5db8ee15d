#pragma once

#include "config/cell.hpp"
#include "config/key_table.hpp"
#include "config/plan.hpp"
#include "config/scene.hpp"
#include "config/standard.hpp"

// The key tables of the cell, plan and scene files (config/key_table.hpp). Each
// file's table is the one description of its keys; config/README.md shows them.
namespace thermocell::config {

using Feature = std::pair<std::string, std::string>;  // a GenICam feature name and value

const KeyTable<RobotLinkConfig>& robot_keys();
const KeyTable<LampsConfig>& lamps_keys();
const KeyTable<ProjectorConfig>& projector_keys();
const KeyTable<CameraConfig>& camera_keys();
const KeyTable<Feature>& feature_keys();
const KeyTable<PlcConfig>& plc_keys();
const KeyTable<CalibrationConfig>& calibration_keys();
const KeyTable<StorageConfig>& storage_keys();
const KeyTable<LoggingConfig>& logging_keys();
const KeyTable<RealtimeConfig>& realtime_keys();
const KeyTable<ClockConfig>& clock_keys();
const KeyTable<PlanEntry>& plan_entry_keys();
const KeyTable<CellConfig>& cell_keys();

const KeyTable<PartConfig>& part_keys();
const KeyTable<PartConfig>& surface_keys();
const KeyTable<RobotMotion>& motion_keys();
const KeyTable<Excitation>& excitation_keys();
const KeyTable<LockInStep>& lockin_keys();
const KeyTable<FieldPlan>& field_keys();
const KeyTable<PlanConfig>& plan_keys();

const KeyTable<PartDeviation>& part_deviation_keys();
const KeyTable<ThermalMaterial>& material_keys();
const KeyTable<PlantedDefect>& defect_keys();
const KeyTable<RobotErrorModel>& robot_error_keys();
const KeyTable<RobotFaults>& robot_fault_keys();
const KeyTable<RobotSimulation>& robot_simulation_keys();
const KeyTable<SceneCamera>& scene_camera_keys();
const KeyTable<SceneLamps>& scene_lamps_keys();
const KeyTable<SceneProjector>& scene_projector_keys();
const KeyTable<SceneConfig>& scene_keys();

const KeyTable<StandardTolerances>& standard_tolerance_keys();
const KeyTable<StandardCertificate>& standard_keys();

// The files that describe a device of the cell.
struct HandEyeFile {
  Rigid3d flange_from_cam;
  double standoff_mm = 0;  // at which it was calibrated, for the record
};
const KeyTable<CameraIntrinsics>& camera_file_keys();
const KeyTable<HandEyeFile>& hand_eye_keys();
const KeyTable<modbus::Register>& register_keys();
const KeyTable<LampRegisterMap>& lamp_register_keys();
const KeyTable<projector::Dialect>& dialect_keys();

// The resolved plan with the figures derived from it (duration and depth of each
// lock-in frequency), as --check-config prints it.
YAML::Node plan_yaml(const PlanConfig& plan);
YAML::Node scene_yaml(const SceneConfig& scene);

// The key tables of config/README.md, each between "<!-- keys FORMAT -->" and
// "<!-- end keys -->", for the file format named.
std::string readme_key_table(std::string_view format);
inline constexpr std::string_view kKeyTableFormats[] = {"thermocell-cell-v1",
                                                        "thermocell-plan-v1",
                                                        "thermocell-scene-v1",
                                                        "thermocell-lamp-registers-v1",
                                                        "thermocell-camera-v1",
                                                        "thermocell-hand-eye-v1",
                                                        "thermocell-projector-dialect-v1",
                                                        "thermocell-standard-v1"};

}  // namespace thermocell::config
