#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "config/scene.hpp"

// The dry run's grade, from outside the daemon: the scene file's truth against what
// report.json claims, and nothing the daemon computed about the truth. Planted
// defects are where the scene puts them (sim/scene/scene_geometry.hpp, the point
// the renderer uses); the report's found defects are matched to them
// (defect_match.hpp); which planted defects must be found follows from the
// report's own claim of detectable depth per insert kind (report "claims").
namespace thermocell::sim {

class GradeError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Throws GradeError naming the report key that is missing or malformed.
//   scene, detectable_depth_mm (per planted defect's kind), matches, missed,
//   beyond_detectable_depth, false_positives, planted_expected, planted_found,
//   localisation_error_mm {mean, median, max, n}, pose_error_mm and
//   robot_pose_error_mm over the fields, depth (per match whose contrast reaches
//   5 sigma at two frequencies: error and whether it is within 25 % or 0.3 mm),
//   depth_in_model_domain (the same over the defects the report calls wide enough).
//   robot_error {bound_mm, robot_method_fields, robot_method_within_bound,
//   robot_pose_fields, robot_pose_within_bound}: the robot's pose against its model.
nlohmann::json grade_report(const config::SceneConfig& scene, const nlohmann::json& report);

// The largest error the scene's robot model makes at the part: its position error
// at most, all of its warm-up drift, an hour of its steady drift, and its
// orientation error over a lever of kRobotLeverMm, longer than a cell's flange to
// part (the demo cell: 550 mm standoff plus the camera's tool).
inline constexpr double kRobotLeverMm = 1000;
double robot_error_bound_mm(const config::RobotErrorModel& model);

// One JSON object per line of the grade's headline figures, for tools/bench dryrun.
std::string grade_json_lines(const nlohmann::json& grade);

}  // namespace thermocell::sim
