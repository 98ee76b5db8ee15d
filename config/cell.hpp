#pragma once

#include <spdlog/common.h>

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "config/plan.hpp"
#include "config/plant.hpp"
#include "config/web.hpp"
#include "config/scene.hpp"
#include "core/endpoint.hpp"
#include "core/logging.hpp"
#include "protocols/lamp_registers.hpp"
#include "protocols/projector_dialect.hpp"
#include "reconstruction/camera/camera.hpp"
#include "reconstruction/plan/projector_reach.hpp"
#include "reconstruction/geometry/rigid.hpp"

namespace thermocell::config {

using thermocell::Endpoint;  // core/endpoint.hpp

// Simulated: the daemon starts the device's simulator on loopback and talks to it
// with the same driver and wire protocol as to the hardware.
enum class DeviceMode { Simulated, Hardware };

struct RobotLinkConfig {
  enum class EkiRole { Client, Server };
  // The POSCORR limits set in the RSI context of drivers/kuka/krc; the robot refuses
  // larger corrections itself, we refuse to configure them.
  static constexpr double kPosCorrLimitMm = 5;
  static constexpr double kPosCorrLimitDeg = 0.5;
  DeviceMode mode = DeviceMode::Simulated;
  EkiRole eki_role = EkiRole::Client;
  Endpoint eki;  // the robot's EKI socket (client role) or ours (server role)
  // The KRC's IP address; empty: eki.host (client role). See robot_address().
  std::string address;
  int eki_connect_timeout_ms = 3000;
  int eki_heartbeat_ms = 1000;
  int eki_max_in_flight = 1;
  double move_deadline_margin_s = 10;  // added to distance / speed
  // What the robot does at 100 % velocity, for move deadlines only (KR C4 CP defaults).
  double speed_at_100pct_mm_s = 2000;
  double rotation_at_100pct_deg_s = 120;
  Endpoint rsi;                        // where thermocell listens for the robot's <Rob> packets
  int rsi_cycle_ms = 4;                // 4 (IPO_FAST) or 12 (IPO)
  std::string rsi_sensor_type = "ImFree";
  // Corrections thermocell may send (RKorr, mm and degrees per cycle), zero unless
  // asked for; never above kPosCorrLimitMm / kPosCorrLimitDeg.
  double rsi_max_correction_mm = 0.5;
  double rsi_max_correction_deg = 0.05;
  int rsi_late_reply_us = 1000;  // an answer later than this after the receive counts as late
  int rsi_silence_ms = 100;      // no packet for this long: the robot stopped RSI
  double standstill_tolerance_mm = 0.05;
  double standstill_tolerance_deg = 0.01;
  void check() const;  // the key table's ranges and rules (config::check_keys); throws Error
};

// The one address RSI answers and the EKI server accepts.
inline const std::string& robot_address(const RobotLinkConfig& c) { return c.address.empty() ? c.eki.host : c.address; }

struct LampsConfig {
  enum class Profile { Setpoint, Generator };
  DeviceMode mode = DeviceMode::Simulated;
  Endpoint endpoint;
  int unit_id = 1;
  Profile profile = Profile::Setpoint;
  std::filesystem::path register_map_file;
  LampRegisterMap register_map;  // its profile matches `profile`
  int response_timeout_ms = 200;
  int watchdog_ms = 1000;        // device sets 0 % power when no telegram arrives in this time
  double max_on_time_s = 1800;   // per lock-in run
  double setpoint_rate_hz = 50;  // setpoint profile: telegrams per second, >= 50 per period
  void check() const;  // the key table's ranges and rules (config::check_keys); throws Error
};

struct ProjectorConfig {
  enum class Mark { Circle, Cross };
  std::string name = "projector";  // unique in the cell; plans name it per reference point
  DeviceMode mode = DeviceMode::Simulated;
  Endpoint endpoint;
  int timeout_ms = 2000;
  double max_alignment_residual_mm = 0.4;  // refuse to project above (thesis saw 0.12-0.4)
  Mark mark = Mark::Circle;
  double mark_size_mm = 2;
  std::filesystem::path dialect_file;
  projector::Dialect dialect;  // command templates and reply patterns (config/projectors/)
  // Where it stands and what it reaches, in part coordinates (the pose its alignment
  // to the jig gives, reconstruction/plan/projector_reach.hpp).
  Eigen::Vector3d position_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d aim_mm = Eigen::Vector3d::Zero();  // a point on its optical axis
  double field_of_view_deg = 60;
  double min_range_mm = 500;
  double max_range_mm = 10000;
  double min_incidence_deg = 15;
  ProjectorSite site() const;
  void check() const;  // the key table's ranges and rules (config::check_keys); throws Error
};

struct CameraConfig {
  DeviceMode mode = DeviceMode::Simulated;
  std::string device;          // IP address, serial number or Aravis device id
  int buffer_count = 32;
  int packet_size_bytes = 0;   // 0: negotiate, never above the path MTU
  int frame_timeout_ms = 1000;
  // Opening by serial number or Aravis id needs discovery (a broadcast on every
  // interface); by IP address it never happens unless this is set.
  bool discovery = false;
  // GVSP socket receive buffer, fixed (not grown by Aravis); must not exceed
  // net.core.rmem_max or the kernel silently caps it.
  int socket_buffer_bytes = 8 * 1024 * 1024;
  bool packet_resend = true;  // ask the camera to resend lost GVSP packets
  // Camera-specific GenICam features set after connecting, in this order, and
  // recorded with every dataset (for example FLIR IRFormat: TemperatureLinear10mK).
  std::vector<std::pair<std::string, std::string>> features;
  void check() const;  // the key table's ranges and rules (config::check_keys); throws Error
};

struct PlcConfig {
  DeviceMode mode = DeviceMode::Simulated;
  Endpoint listen;  // thermocell is the Modbus TCP server
  std::vector<std::string> allowed_clients;
  int unit_id = 1;
  int heartbeat_timeout_ms = 1500;
  void check() const;  // the key table's ranges and rules (config::check_keys); throws Error
};

struct CalibrationConfig {
  std::filesystem::path intrinsics_file;
  CameraIntrinsics intrinsics;
  std::filesystem::path hand_eye_file;
  Rigid3d flange_from_cam;
};

struct StorageConfig {
  std::filesystem::path jobs_root;
  double min_free_gb = 2;
  bool report_pdf = true;
};

using LoggingConfig = logging::Settings;

struct RealtimeConfig {
  enum class Policy { Off, BestEffort, Enforce };
  Policy policy = Policy::BestEffort;
  int rsi_priority = 80;  // SCHED_FIFO
  int rsi_cpu = -1;       // -1: no affinity
  bool lock_memory = true;
};

struct ClockConfig {
  enum class Kind { Steady, Scaled };
  Kind kind = Kind::Steady;
  double scale = 1;  // 1 unless kind is Scaled (the loader refuses anything else)
};

struct PlanEntry {
  int number = 0;  // what the PLC writes to select it
  PlanConfig plan;
};

struct CellConfig {
  std::filesystem::path file;
  std::string name;
  RobotLinkConfig robot;
  LampsConfig lamps;
  std::vector<ProjectorConfig> projectors;  // at least one
  CameraConfig camera;
  PlcConfig plc;
  CalibrationConfig calibration;
  StorageConfig storage;
  LoggingConfig logging;
  RealtimeConfig realtime;
  ClockConfig clock;
  PlantConfig plant;
  std::optional<WebConfig> web;  // absent: no web server
  std::vector<PlanEntry> plans;
  std::optional<SceneConfig> scene;  // present when any device is simulated

  bool any_simulated() const;
  bool all_simulated() const;
  void check() const;  // the key table's ranges and rules (config::check_keys); throws Error
};

std::string_view to_string(DeviceMode mode);
std::string_view to_string(RealtimeConfig::Policy policy);
std::string_view to_string(ClockConfig::Kind kind);
std::string_view to_string(LampsConfig::Profile profile);
std::string_view to_string(ProjectorConfig::Mark mark);
std::string_view to_string(RobotLinkConfig::EkiRole role);

}  // namespace thermocell::config
