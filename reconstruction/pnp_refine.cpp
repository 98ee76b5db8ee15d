#include <Eigen/Dense>
#include <cmath>

#include "reconstruction/pnp.hpp"

namespace thermocell {
namespace {

// Pixel residual of one point and its Jacobian with respect to the pose update
// (omega, dt), where R <- exp(omega) R and t <- t + dt.
bool residual_and_jacobian(const CameraIntrinsics& camera, const Rigid3d& pose, const Eigen::Vector3d& point,
                           const Eigen::Vector2d& pixel, Eigen::Vector2d& residual, Eigen::Matrix<double, 2, 6>& j) {
  const Eigen::Vector3d x = pose * point;
  if (x.z() <= 1e-9) return false;
  const Eigen::Vector2d normalized = x.head<2>() / x.z();
  residual = normalized_to_pixel(camera, distort_normalized(camera, normalized)) - pixel;
  Eigen::Matrix<double, 2, 3> d_normalized;
  d_normalized << 1 / x.z(), 0, -x.x() / (x.z() * x.z()), 0, 1 / x.z(), -x.y() / (x.z() * x.z());
  Eigen::Matrix2d d_pixel;
  d_pixel << camera.fx, camera.skew, 0, camera.fy;
  const Eigen::Matrix<double, 2, 3> d_point = d_pixel * distortion_jacobian(camera, normalized) * d_normalized;
  // d(exp(w) R p + t)/dw at w = 0 is -[R p]x.
  j.leftCols<3>() = -d_point * skew(x - pose.translation());
  j.rightCols<3>() = d_point;
  return true;
}

double cost(const CameraIntrinsics& camera, const Rigid3d& pose, const std::vector<Eigen::Vector3d>& points,
            const std::vector<Eigen::Vector2d>& pixels) {
  double sum = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d x = pose * points[i];
    if (x.z() <= 1e-9) return std::numeric_limits<double>::infinity();
    sum += (project(camera, x) - pixels[i]).squaredNorm();
  }
  return sum;
}

Rigid3d apply_update(const Rigid3d& pose, const Eigen::Matrix<double, 6, 1>& delta) {
  const Eigen::Matrix3d rotation = rotation_from_vector(delta.head<3>());
  return Rigid3d(rotation * pose.rotation_matrix(), pose.translation() + delta.tail<3>());
}

}  // namespace

Eigen::Matrix<double, 2, 6> projection_jacobian(const CameraIntrinsics& camera, const Rigid3d& cam_from_part,
                                                const Eigen::Vector3d& point_in_part) {
  Eigen::Vector2d residual;
  Eigen::Matrix<double, 2, 6> j = Eigen::Matrix<double, 2, 6>::Zero();
  residual_and_jacobian(camera, cam_from_part, point_in_part, Eigen::Vector2d::Zero(), residual, j);
  return j;
}

PoseRefinement refine_pose(const CameraIntrinsics& camera, const std::vector<Eigen::Vector3d>& points,
                           const std::vector<Eigen::Vector2d>& pixels, const Rigid3d& initial) {
  PoseRefinement out;
  Rigid3d pose = initial;
  double current = cost(camera, pose, points, pixels);
  double lambda = 1e-3;
  constexpr int kMaxIterations = 100;
  Eigen::Matrix<double, 6, 6> jtj;
  Eigen::Matrix<double, 6, 1> jtr;
  for (int iteration = 0; iteration < kMaxIterations && std::isfinite(current); ++iteration) {
    jtj.setZero();
    jtr.setZero();
    Eigen::Vector2d r;
    Eigen::Matrix<double, 2, 6> j;
    for (std::size_t i = 0; i < points.size(); ++i) {
      if (!residual_and_jacobian(camera, pose, points[i], pixels[i], r, j)) continue;
      jtj += j.transpose() * j;
      jtr += j.transpose() * r;
    }
    out.iterations = iteration + 1;
    bool improved = false;
    // Marquardt's damping of the diagonal; raise it until a step lowers the cost.
    for (int attempt = 0; attempt < 6 && !improved; ++attempt) {
      Eigen::Matrix<double, 6, 6> damped = jtj;
      damped.diagonal() += lambda * jtj.diagonal().cwiseMax(1e-12);
      const Eigen::Matrix<double, 6, 1> delta = damped.ldlt().solve(-jtr);
      const Rigid3d candidate = apply_update(pose, delta);
      const double next = cost(camera, candidate, points, pixels);
      if (next < current) {
        // Relative cost change 1e-12 moves the pose by ~1e-6 of its standard
        // deviation; exact data keep converging quadratically to rounding.
        const bool converged = current - next < 1e-12 * current ||
                               delta.norm() < 1e-12 * (1 + pose.translation().norm());
        pose = candidate;
        current = next;
        lambda = std::max(lambda / 10, 1e-12);
        improved = true;
        if (converged) iteration = kMaxIterations;
      } else {
        lambda *= 10;
      }
    }
    if (!improved) break;  // at a minimum to machine precision
  }
  // Information at the final pose, for the covariance.
  jtj.setZero();
  Eigen::Vector2d r;
  Eigen::Matrix<double, 2, 6> j;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (residual_and_jacobian(camera, pose, points[i], pixels[i], r, j)) jtj += j.transpose() * j;
  }
  out.cam_from_part = pose;
  out.information = jtj;
  out.rms_px = std::sqrt(current / static_cast<double>(points.size()));
  return out;
}

}  // namespace thermocell
