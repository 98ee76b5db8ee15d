#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "reconstruction/camera/camera.hpp"
#include "reconstruction/mesh/mesh.hpp"
#include "reconstruction/camera/pnp.hpp"
#include "reconstruction/camera/projection.hpp"
#include "reconstruction/geometry/rigid.hpp"
#include "reconstruction/model/texture.hpp"

// Which camera pose a field is mapped with (ARCHITECTURE.md "Pose of the camera
// for each field"), and how far two poses disagree on the part.
namespace thermocell {

enum class PoseMethod { Pnp, Robot, Hybrid };
std::string_view to_string(PoseMethod method);

// A field whose PnP residual is above this did not find its spots right: the robot
// pose is kept instead (the spot detector's figure is ~0.1-0.3 px, the thesis ~1 px).
inline constexpr double kMaxPnpRmsPx = 3.0;

// Where the same pixel lands on the part under two camera poses: for each point on
// the part seen by `a`, its viewing ray in `b` intersected with the plane through
// the point facing `a`'s optical axis. The mean and the largest distance, in mm.
struct MappingError {
  double mean_mm = 0;
  double max_mm = 0;
};
MappingError mapping_error(const Rigid3d& cam_from_part_a, const Rigid3d& cam_from_part_b,
                           const std::vector<Eigen::Vector3d>& points_in_part);

struct PoseSelection {
  PoseMethod method = PoseMethod::Robot;  // the pose actually used
  Rigid3d cam_from_part;                  // used
  std::optional<PnpResult> pnp;           // when at least four spots were there to solve
  std::optional<MappingError> robot_vs_pnp;
  std::string problem;                    // why the pose fell back to the robot's
};

// The plan asked for `wanted`. PnP needs four spots and a residual within
// kMaxPnpRmsPx, the hybrid refinement three spots; short of that the robot pose is
// used and `problem` says why. `reference_points` are the field's laser points, for
// the robot-vs-PnP disagreement.
PoseSelection select_pose(PoseMethod wanted, const CameraIntrinsics& intrinsics, const Rigid3d& cam_from_part_robot,
                          const std::vector<PnpCorrespondence>& spots,
                          const std::vector<Eigen::Vector3d>& reference_points);

// Where a field's mapping errors are measured: its laser points when there are
// any; without (the robot method), the point under the image centre and four
// around it, at the distance of the nearest part vertex.
std::vector<Eigen::Vector3d> evaluation_points(const std::vector<Eigen::Vector3d>& reference_points, const Mesh& mesh,
                                               const Rigid3d& cam_from_part);

// Refers a field's phase image to its own sound area, the circular median over the
// part it sees (every seventh visible vertex), wrapped to (-pi, pi]. Each lock-in run's
// phase reference carries its own timing error (tens of mrad per ms of lamp
// latency at 0.4 Hz), which would otherwise show as a step at every field seam.
// Returns the offset removed; nothing (the image unchanged) when no visible
// vertex has a finite phase.
std::optional<float> reference_phase(cv::Mat& phase, const std::vector<VisibleVertex>& visible);

}  // namespace thermocell
