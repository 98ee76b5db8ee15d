#pragma once

#include <Eigen/Core>
#include <array>
#include <vector>

#include "reconstruction/geometry/rigid.hpp"

namespace thermocell {

// Orthogonal distance regression plane of a point set (SVD of the centred points):
// how far the points are from coplanar. singular_value_ratio is s3 / s2 (0: exactly
// planar; about 1: as thick as wide).
struct PlaneFit {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  std::array<double, 3> singular_values{};  // descending
  double rms_distance_mm = 0;
  double singular_value_ratio = 0;
};
PlaneFit fit_plane(const std::vector<Eigen::Vector3d>& points);

// The rigid transform that best maps `from` onto `to` in the least-squares sense
// (Kabsch / Umeyama without scale): returns to_from_from. Needs 3 points not on a line.
Rigid3d align_points(const std::vector<Eigen::Vector3d>& from, const std::vector<Eigen::Vector3d>& to);

Eigen::Matrix3d skew(const Eigen::Vector3d& v);
// Rotation matrix of a rotation vector (Rodrigues).
Eigen::Matrix3d rotation_from_vector(const Eigen::Vector3d& omega);

}  // namespace thermocell
