#include "reconstruction/camera/pose_selection.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "core/enum_names.hpp"

namespace thermocell {

constexpr std::string_view kPoseMethodNames[] = {"pnp", "robot", "hybrid"};

std::string_view to_string(PoseMethod method) {
  return name_at(kPoseMethodNames, method);
}

MappingError mapping_error(const Rigid3d& cam_from_part_a, const Rigid3d& cam_from_part_b,
                           const std::vector<Eigen::Vector3d>& points_in_part) {
  MappingError out;
  if (points_in_part.empty()) return out;
  const Rigid3d part_from_b = cam_from_part_b.inverse();
  const Eigen::Vector3d normal = cam_from_part_a.rotation().conjugate() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d origin_b = part_from_b.translation();
  for (const auto& p : points_in_part) {
    const Eigen::Vector3d ray_in_cam = (cam_from_part_a * p).normalized();
    const Eigen::Vector3d ray = part_from_b.rotation() * ray_in_cam;
    const double along = normal.dot(p - origin_b) / normal.dot(ray);
    const double d = (origin_b + along * ray - p).norm();
    out.mean_mm += d / static_cast<double>(points_in_part.size());
    out.max_mm = std::max(out.max_mm, d);
  }
  return out;
}

PoseSelection select_pose(PoseMethod wanted, const CameraIntrinsics& intrinsics, const Rigid3d& cam_from_part_robot,
                          const std::vector<PnpCorrespondence>& spots,
                          const std::vector<Eigen::Vector3d>& reference_points) {
  PoseSelection r;
  r.cam_from_part = cam_from_part_robot;
  if (spots.size() >= 4) {
    r.pnp = solve_pnp(intrinsics, spots);
    if (r.pnp->ok) r.robot_vs_pnp = mapping_error(cam_from_part_robot, r.pnp->cam_from_part, reference_points);
  }
  if (wanted == PoseMethod::Pnp) {
    if (r.pnp && r.pnp->ok && r.pnp->rms_px <= kMaxPnpRmsPx) {
      r.method = PoseMethod::Pnp;
      r.cam_from_part = r.pnp->cam_from_part;
      return r;
    }
    r.problem = !r.pnp       ? "only " + std::to_string(spots.size()) + " spots found, PnP needs 4"
                : !r.pnp->ok ? "PnP failed: " + r.pnp->failure
                             : "PnP residual " + std::to_string(r.pnp->rms_px) + " px above " + std::to_string(kMaxPnpRmsPx);
    r.problem += "; the robot pose is used";
  } else if (wanted == PoseMethod::Hybrid) {
    if (spots.size() < 3) {
      r.problem = "too few spots to refine the robot pose; the robot pose is used";
      return r;
    }
    std::vector<Eigen::Vector3d> points;
    std::vector<Eigen::Vector2d> pixels;
    for (const auto& c : spots) {
      points.push_back(c.point_in_part);
      pixels.push_back(c.pixel);
    }
    const PoseRefinement refined = refine_pose(intrinsics, points, pixels, cam_from_part_robot);
    if (refined.rms_px <= kMaxPnpRmsPx) {
      r.method = PoseMethod::Hybrid;
      r.cam_from_part = refined.cam_from_part;
    } else {
      r.problem = "the spots do not refine the robot pose (" + std::to_string(refined.rms_px) + " px); the robot pose is used";
    }
  }
  return r;
}

std::vector<Eigen::Vector3d> evaluation_points(const std::vector<Eigen::Vector3d>& reference_points, const Mesh& mesh,
                                               const Rigid3d& cam_from_part) {
  if (!reference_points.empty()) return reference_points;
  const Rigid3d part_from_cam = cam_from_part.inverse();
  double standoff = std::numeric_limits<double>::infinity();
  for (const auto& v : mesh.vertices) standoff = std::min(standoff, (v.cast<double>() - part_from_cam.translation()).norm());
  std::vector<Eigen::Vector3d> points;
  for (const auto& [x, y] : {std::pair{0.0, 0.0}, {-0.15, -0.12}, {0.15, -0.12}, {-0.15, 0.12}, {0.15, 0.12}}) {
    points.push_back(part_from_cam * Eigen::Vector3d(x * standoff, y * standoff, standoff));
  }
  return points;
}

std::optional<float> reference_phase(cv::Mat& phase, const std::vector<VisibleVertex>& visible) {
  constexpr auto kTwoPi = static_cast<float>(2 * std::numbers::pi);
  std::vector<float> samples;
  double c = 0, s = 0;
  for (std::size_t i = 0; i < visible.size(); i += 7) {
    const float p = sample_phase(phase, visible[i].u, visible[i].v);
    if (!std::isfinite(p)) continue;
    samples.push_back(p);
    c += std::cos(p);
    s += std::sin(p);
  }
  if (samples.empty()) return std::nullopt;
  // A phase on a circle has no order: near +-pi a plain median of the samples lands
  // between the two ends of the wrap, far from either. So the samples are first
  // turned about their circular mean, where they lie well inside (-pi, pi], and the
  // median (robust against the defects in view) is taken there.
  const auto mean = static_cast<float>(std::atan2(s, c));
  for (float& p : samples) p = std::remainder(p - mean, kTwoPi);
  std::nth_element(samples.begin(), samples.begin() + static_cast<std::ptrdiff_t>(samples.size() / 2), samples.end());
  const float offset = std::remainder(mean + samples[samples.size() / 2], kTwoPi);
  cv::Mat referenced = phase - offset;
  for (int y = 0; y < referenced.rows; ++y) {
    for (float& p : cv::Mat_<float>(referenced.row(y))) p = std::remainder(p, kTwoPi);
  }
  phase = referenced;
  return offset;
}

}  // namespace thermocell
