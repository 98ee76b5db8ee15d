#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "config/plan.hpp"
#include "reconstruction/camera/camera.hpp"
#include "reconstruction/geometry/rigid.hpp"

namespace thermocell::config {

// A subsurface defect planted in the simulated part.
struct PlantedDefect {
  enum class Shape { Circle, Square };
  enum class Kind { AirGap, PtfeFilm, ReleaseFilm, AluminiumFoil };
  std::string id;
  Shape shape = Shape::Circle;
  double size_mm = 0;  // diameter or side
  Eigen::Vector3d center_in_part = Eigen::Vector3d::Zero();  // the simulator takes the nearest surface point
  double depth_mm = 0;  // below the surface, to the defect's top face
  Kind kind = Kind::AirGap;
  // The layer's thickness: a defect is a thin layer of its material in the laminate
  // (sim/scene/defect_physics.hpp). 0: the kind's typical insert (default_thickness_mm).
  double thickness_mm = 0;
};

// The typical thickness of a planted insert of this kind (mm): PTFE and release
// films as used for reference panels, an air gap as a dry delamination opens.
double default_thickness_mm(PlantedDefect::Kind kind);
double thickness_mm(const PlantedDefect& defect);  // its own or its kind's

// The real part deviates from its CAD mesh along the normal by a smooth field
// (springback and waviness): a seeded sum of plane waves of this wavelength whose
// peak is `amplitude_mm`. The renderer uses the real surface; the reconstruction
// the nominal mesh.
struct PartDeviation {
  double amplitude_mm = 0;
  double length_mm = 300;
};

struct ThermalMaterial {
  std::string name;
  double diffusivity_mm2_s = 0;      // through the thickness
  double conductivity_w_mk = 0;      // through the thickness
  double thickness_mm = 0;           // back wall
  double emissivity = 0;
  double in_plane_anisotropy = 1;    // diffusivity along the fibres / across them
  Eigen::Vector3d fibre_direction_in_part = Eigen::Vector3d::UnitX();
};

// Absolute robot error as measured in the seed thesis: 0.5-2.6 mm depending on the
// pose, about 0.05 deg orientation, +1.25 mm thermal drift over 5 h.
struct RobotErrorModel {
  double position_error_min_mm = 0.5;
  double position_error_max_mm = 2.6;
  double orientation_error_deg = 0.05;
  double thermal_drift_mm_per_h = 0.25;
  // Warm-up: the drift until the motors settle (thesis: 1.25 mm over the first
  // hour), reaching 1 - 1/e of it after `warm_up_minutes`.
  double warm_up_drift_mm = 0;
  double warm_up_minutes = 20;
};

// Faults the robot simulator injects, by the count of RSI cycles or of moves
// (0: never). Moves count from 1 in the order the simulator receives them.
struct RobotFaults {
  int rsi_drop_every = 0;      // the robot's packet is lost
  int rsi_garble_every = 0;    // the robot sends a malformed packet
  int rsi_late_every = 0;      // the robot sends a packet late by rsi_late_ms
  double rsi_late_ms = 0;
  int refuse_move = 0;         // answered with an error instead of moving
  int disconnect_in_move = 0;  // the EKI link drops halfway through this move
  int estop_in_move = 0;       // E-stop halfway through this move
  double creep_mm_s = 0;       // the reported pose creeps while standing (a slipping brake)
};

// The simulated KRC: its motion limits and its RSI timeout (the ETHERNET object's
// Timeout: late answers in a row after which RSI stops and the robot with it).
struct RobotSimulation {
  double max_speed_mm_s = 2000;   // at 100 % velocity
  double max_accel_mm_s2 = 2000;
  double max_rotation_deg_s = 120;
  int rsi_timeout_packets = 100;
  double rsi_reply_window_ms = 0;  // an answer later than this counts as late; 0: the cycle
  RobotFaults faults;
};

struct SceneCamera {
  std::filesystem::path intrinsics_file;
  CameraIntrinsics true_intrinsics;
  // true flange_from_cam = calibrated flange_from_cam * calibration_error
  Rigid3d calibration_error;
  double netd_mk = 22;  // noise-equivalent temperature difference
  int bits = 14;        // digitisation depth inside the Mono16 word
  double counts_per_kelvin = 100;
  double ambient_k = 295.15;
  // Fixed-pattern non-uniformity left after the camera's NUC, per pixel (sigma),
  // bad pixels (stuck at a random count), and the offset's slow drift until the
  // next NUC, which thermocell never triggers during a job.
  double fpn_offset_mk = 0;
  double fpn_gain_pct = 0;
  int bad_pixels = 0;
  double nuc_drift_mk_per_h = 0;
};

struct SceneLamps {
  double irradiance_w_m2 = 0;  // on the part at 100 % power and normal incidence
  double time_constant_s = 0;  // first-order lag of the halogen filament
  double edge_falloff = 0.25;  // irradiance lost at the image corners (the lamps' pattern)
  double pattern_nonuniformity_pct = 0;  // smooth hot and cold patches of the reflectors (sigma)
  double drift_pct_per_h = 0;            // irradiance drift as the filaments age over a job
};

// The laser projector as the simulated world sees it.
struct SceneProjector {
  double alignment_residual_mm = 0.2;  // of its fit to the jig's reflectors (thesis: 0.12-0.4)
  double spot_delta_k = 2.0;           // heating of a lit mark's centre, when laser_power_mw is 0
  // The true pose differs from the calibrated one by a seeded rigid error whose RMS
  // displacement over the part equals the alignment residual.
  bool pose_error = false;
  double pointing_jitter_mm = 0;  // per point (sigma, each axis across the beam)
  Eigen::Vector3d position_in_part = Eigen::Vector3d(0, 0, 3000);  // the beam's origin
  // Spot heating from the absorbed laser power and the dwell (sim/scene/spot_heating.hpp);
  // 0: the fixed spot_delta_k.
  double laser_power_mw = 0;
  double beam_diameter_mm = 1.0;  // 1/e^2 on a surface square to the beam
};

struct SceneConfig {
  std::filesystem::path file;
  std::string name;
  PartConfig part;
  PartDeviation part_deviation;
  ThermalMaterial material;
  std::vector<PlantedDefect> defects;
  RobotErrorModel robot_error;
  RobotSimulation robot;
  SceneCamera camera;
  SceneLamps lamps;
  SceneProjector projector;
  std::uint64_t seed = 1;
  void check() const;  // the key table's ranges and rules (config::check_keys); throws Error
};

std::string_view to_string(PlantedDefect::Shape shape);
std::string_view to_string(PlantedDefect::Kind kind);

}  // namespace thermocell::config
