#pragma once

#include <nlohmann/json.hpp>

#include <Eigen/Core>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "reconstruction/model/texture.hpp"

// A measured field on disk (ARCHITECTURE.md "Job directory", fields/<n>/); this file
// is the one reader and writer of the folder:
//   pose.json          {"field_id": n, "cam_from_part": 4x4 rows (mm), "camera": {width_px, height_px,
//                       fx, fy, cx, cy, skew, distortion: [k1, k2, p1, p2, k3]}}; the reconstruction adds
//                       the pose method, the PnP result and the robot's disagreement
//   amplitude_<f>.tiff, phase_<f>.tiff   32-bit float, one pair per lock-in frequency f in Hz
//                                        as the shortest decimal ("0.4", "0.05")
//   spots.json         {"field_id", "spots": [{index, point_mm, predicted_px, found, pixel, ncc, peak_snr | reason}]}
//   robot_pose.json    {"field_id", "cam_from_part" (from the robot and the calibration),
//                       "base_from_tool_actual_kuka": [X Y Z A B C], "in_position_s"}
//   truth.json         dry runs only: {"field_id", "cam_from_part"} as the simulator knows it
// Files are written to a temporary name and renamed.
namespace thermocell {

// A lock-in frequency as the file names write it: the shortest decimal ("0.4", "0.05").
std::string frequency_name(double frequency_hz);
void write_field(const std::filesystem::path& dir, const FieldData& field);
// pose.json's document; callers may add keys (the readers ignore what they do not know).
nlohmann::json pose_json(int field_id, const ViewCamera& camera);
// A transform as four rows of four numbers, and back (from_matrix's checks; throws on bad input).
nlohmann::json matrix_json(const Rigid3d& transform);
Rigid3d matrix_from_json(const nlohmann::json& rows);
// A 32-bit float TIFF written under a temporary name and renamed.
void write_float_tiff(const std::filesystem::path& file, const cv::Mat& image);
// Throws std::runtime_error naming the file and what is wrong.
FieldData read_field(const std::filesystem::path& dir);
// Every sub-folder of `fields_dir` holding a pose.json, in field-id order.
std::vector<FieldData> read_fields(const std::filesystem::path& fields_dir);

// One reference point's laser spot as the field measured it.
struct SpotRecord {
  int index = 0;
  Eigen::Vector3d point_in_part = Eigen::Vector3d::Zero();
  Eigen::Vector2d predicted_px = Eigen::Vector2d::Zero();
  bool found = false;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  // when found
  double ncc = 0;
  double peak_snr = 0;
  std::string reason;  // when not found
};
void write_spots(const std::filesystem::path& dir, int field_id, const std::vector<SpotRecord>& spots);
// Throws std::runtime_error naming the file and the entry.
std::vector<SpotRecord> read_spots(const std::filesystem::path& dir);

// The camera pose the robot's actual flange pose and the calibration give.
struct RobotPoseRecord {
  int field_id = 0;
  Rigid3d cam_from_part;
  Rigid3d base_from_tool_actual;
  double in_position_s = 0;
};
void write_robot_pose(const std::filesystem::path& dir, const RobotPoseRecord& pose);
RobotPoseRecord read_robot_pose(const std::filesystem::path& dir);

// Dry runs: the simulator's true camera pose; nothing when the folder has none.
void write_truth(const std::filesystem::path& dir, int field_id, const Rigid3d& cam_from_part);
std::optional<Rigid3d> read_truth(const std::filesystem::path& dir);

// Whether pose.json already carries the reconstruction's pose (a resumed job
// leaves it as it is: the same inputs give the same pose).
bool pose_reconstructed(const std::filesystem::path& dir);
// Replaces pose.json, durably.
void write_pose(const std::filesystem::path& dir, const nlohmann::json& pose);

}  // namespace thermocell
