#include "reconstruction/geometry/frames.hpp"

#include <cmath>
#include <numbers>

namespace thermocell {
namespace {

constexpr double kDegPerRad = 180.0 / std::numbers::pi;

Eigen::Matrix3d rz(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }
Eigen::Matrix3d ry(double b) { return Eigen::AngleAxisd(b, Eigen::Vector3d::UnitY()).toRotationMatrix(); }
Eigen::Matrix3d rx(double c) { return Eigen::AngleAxisd(c, Eigen::Vector3d::UnitX()).toRotationMatrix(); }

// Maps -180 to +180 so that each orientation has one A and one C.
double to_half_open_deg(double rad) {
  const double deg = rad * kDegPerRad;
  return deg <= -180.0 ? deg + 360.0 : deg;
}

}  // namespace

Rigid3d from_kuka(const KukaPose& pose) {
  const Eigen::Matrix3d r = rz(pose.a_deg / kDegPerRad) * ry(pose.b_deg / kDegPerRad) * rx(pose.c_deg / kDegPerRad);
  return Rigid3d(r, Eigen::Vector3d(pose.x_mm, pose.y_mm, pose.z_mm));
}

KukaPose to_kuka(const Rigid3d& transform) {
  const Eigen::Matrix3d r = transform.rotation_matrix();
  double a = 0;
  double b = 0;
  double c = 0;
  // First column of R is (cA cB, sA cB, -sB): its horizontal part vanishes at B = +-90.
  const double cos_b_squared = r(0, 0) * r(0, 0) + r(1, 0) * r(1, 0);
  if (cos_b_squared < 1e-24) {
    b = r(2, 0) < 0 ? std::numbers::pi / 2 : -std::numbers::pi / 2;
    a = std::atan2(-r(0, 1), r(1, 1));
  } else {
    // Peel the rotations off one at a time so that each angle absorbs the rounding
    // of the previous one; reading all three from R directly loses digits near B = +-90.
    a = std::atan2(r(1, 0), r(0, 0));
    const Eigen::Matrix3d without_a = rz(a).transpose() * r;
    b = std::atan2(-without_a(2, 0), without_a(0, 0));
    const Eigen::Matrix3d only_c = ry(b).transpose() * without_a;
    c = std::atan2(only_c(2, 1), only_c(1, 1));
  }
  const Eigen::Vector3d& t = transform.translation();
  return KukaPose{t.x(), t.y(), t.z(), to_half_open_deg(a), b * kDegPerRad, to_half_open_deg(c)};
}

}  // namespace thermocell
