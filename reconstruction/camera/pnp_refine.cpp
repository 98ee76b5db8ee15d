#include <Eigen/Dense>
#include <cmath>
#include <limits>

#include "reconstruction/camera/pnp.hpp"

namespace thermocell {
namespace {

// Pixel residual of one point in camera coordinates `x` (= R p + t) and its
// Jacobian with respect to the pose update (omega, dt), where R <- exp(omega) R and
// t <- t + dt.
bool residual_and_jacobian(const CameraIntrinsics& camera, const Eigen::Vector3d& x, const Eigen::Vector3d& t,
                           const Eigen::Vector2d& pixel, Eigen::Vector2d& residual, Eigen::Matrix<double, 2, 6>& j) {
  if (x.z() <= 1e-9) return false;
  const Eigen::Vector2d normalized = x.head<2>() / x.z();
  residual = normalized_to_pixel(camera, distort_normalized(camera, normalized)) - pixel;
  Eigen::Matrix<double, 2, 3> d_normalized;
  d_normalized << 1 / x.z(), 0, -x.x() / (x.z() * x.z()), 0, 1 / x.z(), -x.y() / (x.z() * x.z());
  Eigen::Matrix2d d_pixel;
  d_pixel << camera.fx, camera.skew, 0, camera.fy;
  const Eigen::Matrix<double, 2, 3> d_point = d_pixel * distortion_jacobian(camera, normalized) * d_normalized;
  // d(exp(w) R p + t)/dw at w = 0 is -[R p]x.
  j.leftCols<3>() = -d_point * skew(x - t);
  j.rightCols<3>() = d_point;
  return true;
}

// The cost (sum of squared pixel residuals; infinite with a point behind the
// camera) and the normal equations of one pose, in one pass over the points.
struct Linearisation {
  double cost = 0;
  Eigen::Matrix<double, 6, 6> jtj = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> jtr = Eigen::Matrix<double, 6, 1>::Zero();
};

Linearisation linearise(const CameraIntrinsics& camera, const Rigid3d& pose, const std::vector<Eigen::Vector3d>& points,
                        const std::vector<Eigen::Vector2d>& pixels) {
  Linearisation out;
  const Eigen::Matrix3d r = pose.rotation_matrix();
  const Eigen::Vector3d& t = pose.translation();
  Eigen::Vector2d residual;
  Eigen::Matrix<double, 2, 6> j;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d x = r * points[i] + t;
    if (!residual_and_jacobian(camera, x, t, pixels[i], residual, j)) {
      out.cost = std::numeric_limits<double>::infinity();
      continue;
    }
    out.cost += residual.squaredNorm();
    out.jtj.noalias() += j.transpose() * j;
    out.jtr.noalias() += j.transpose() * residual;
  }
  return out;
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
  residual_and_jacobian(camera, cam_from_part * point_in_part, cam_from_part.translation(), Eigen::Vector2d::Zero(),
                        residual, j);
  return j;
}

PoseRefinement refine_pose(const CameraIntrinsics& camera, const std::vector<Eigen::Vector3d>& points,
                           const std::vector<Eigen::Vector2d>& pixels, const Rigid3d& initial) {
  PoseRefinement out;
  Rigid3d pose = initial;
  Linearisation current = linearise(camera, pose, points, pixels);
  double lambda = 1e-3;
  constexpr int kMaxIterations = 100;
  for (int iteration = 0; iteration < kMaxIterations && std::isfinite(current.cost); ++iteration) {
    out.iterations = iteration + 1;
    bool improved = false;
    // Marquardt's damping of the diagonal; raise it until a step lowers the cost.
    for (int attempt = 0; attempt < 6 && !improved; ++attempt) {
      Eigen::Matrix<double, 6, 6> damped = current.jtj;
      damped.diagonal() += lambda * current.jtj.diagonal().cwiseMax(1e-12);
      const Eigen::Matrix<double, 6, 1> delta = damped.ldlt().solve(-current.jtr);
      const Rigid3d candidate = apply_update(pose, delta);
      Linearisation next = linearise(camera, candidate, points, pixels);
      if (next.cost < current.cost) {
        // A relative cost change of 1e-8 is a pose 1e-4 of its standard deviation
        // from the minimum, at most (the cost is dof sigma^2 there).
        const bool converged = current.cost - next.cost < 1e-8 * current.cost ||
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
  out.cam_from_part = pose;
  out.information = current.jtj;  // at the final pose, for the covariance
  out.rms_px = std::sqrt(current.cost / static_cast<double>(points.size()));
  return out;
}

}  // namespace thermocell
