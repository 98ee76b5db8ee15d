#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace thermocell {

// A rigid transform, named by what it maps: `cam_from_part * point_in_part` is the
// point in camera coordinates, and `base_from_cam = base_from_flange * flange_from_cam`
// composes like the frames read (COLMAP's Rigid3d). Lengths in millimetres.
class Rigid3d {
 public:
  Rigid3d() = default;  // identity
  Rigid3d(const Eigen::Quaterniond& rotation, const Eigen::Vector3d& translation_mm);
  Rigid3d(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation_mm);

  // Rejects a matrix whose rotation part is not orthonormal with determinant +1
  // (tolerance 1e-6) or whose last row is not (0 0 0 1).
  static Rigid3d from_matrix(const Eigen::Matrix4d& matrix);

  const Eigen::Quaterniond& rotation() const { return rotation_; }
  Eigen::Matrix3d rotation_matrix() const { return rotation_.toRotationMatrix(); }
  const Eigen::Vector3d& translation() const { return translation_; }
  Eigen::Matrix4d matrix() const;

  Rigid3d inverse() const;
  Rigid3d operator*(const Rigid3d& rhs) const;
  Eigen::Vector3d operator*(const Eigen::Vector3d& point) const;

 private:
  Eigen::Quaterniond rotation_ = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation_ = Eigen::Vector3d::Zero();
};

// Angle of the rotation that takes `a` to `b`, in radians, in [0, pi].
double rotation_angle_between(const Rigid3d& a, const Rigid3d& b);

}  // namespace thermocell
