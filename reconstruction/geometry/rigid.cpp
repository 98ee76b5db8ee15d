#include "reconstruction/geometry/rigid.hpp"

#include <cmath>
#include <stdexcept>

namespace thermocell {

Rigid3d::Rigid3d(const Eigen::Quaterniond& rotation, const Eigen::Vector3d& translation_mm)
    : rotation_(rotation.normalized()), translation_(translation_mm) {}

Rigid3d::Rigid3d(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation_mm)
    : rotation_(Eigen::Quaterniond(rotation).normalized()), translation_(translation_mm) {}

Rigid3d Rigid3d::from_matrix(const Eigen::Matrix4d& matrix) {
  constexpr double kTolerance = 1e-6;
  const Eigen::Matrix3d r = matrix.topLeftCorner<3, 3>();
  const double orthogonality = (r.transpose() * r - Eigen::Matrix3d::Identity()).norm();
  if (orthogonality > kTolerance || std::abs(r.determinant() - 1.0) > kTolerance) {
    throw std::invalid_argument("Rigid3d::from_matrix: rotation part is not a rotation (|R^T R - I| = " +
                                std::to_string(orthogonality) + ", det = " +
                                std::to_string(r.determinant()) + ")");
  }
  if ((matrix.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > kTolerance) {
    throw std::invalid_argument("Rigid3d::from_matrix: last row is not (0 0 0 1)");
  }
  return Rigid3d(r, matrix.topRightCorner<3, 1>());
}

Eigen::Matrix4d Rigid3d::matrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = rotation_matrix();
  m.topRightCorner<3, 1>() = translation_;
  return m;
}

Rigid3d Rigid3d::inverse() const {
  const Eigen::Quaterniond inv = rotation_.conjugate();
  return Rigid3d(inv, -(inv * translation_));
}

Rigid3d Rigid3d::operator*(const Rigid3d& rhs) const {
  return Rigid3d(rotation_ * rhs.rotation_, rotation_ * rhs.translation_ + translation_);
}

Eigen::Vector3d Rigid3d::operator*(const Eigen::Vector3d& point) const {
  return rotation_ * point + translation_;
}

double rotation_angle_between(const Rigid3d& a, const Rigid3d& b) {
  return a.rotation().angularDistance(b.rotation());
}

}  // namespace thermocell
