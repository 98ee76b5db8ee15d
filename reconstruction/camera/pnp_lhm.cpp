#include <Eigen/Dense>
#include <cmath>

#include "reconstruction/camera/pnp.hpp"

namespace thermocell {
namespace {

// Rotation of the absolute orientation from `points` to `targets` (both n x 3).
Eigen::Matrix3d best_rotation(const std::vector<Eigen::Vector3d>& points, const std::vector<Eigen::Vector3d>& targets) {
  return align_points(points, targets).rotation_matrix();
}

}  // namespace

PnpSolution solve_lhm(const std::vector<Eigen::Vector3d>& points, const std::vector<Eigen::Vector2d>& image,
                      const std::optional<Rigid3d>& seed) {
  PnpSolution out;
  const std::size_t n = points.size();
  if (n < 3) {
    out.failure = "LHM needs at least 3 points, got " + std::to_string(n);
    return out;
  }
  // Line-of-sight projections V_i = v v^T / v^T v (paper, eq. 13).
  std::vector<Eigen::Matrix3d> v(n);
  Eigen::Matrix3d v_sum = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d ray(image[i].x(), image[i].y(), 1.0);
    v[i] = ray * ray.transpose() / ray.squaredNorm();
    v_sum += v[i];
  }
  const double nd = static_cast<double>(n);
  const Eigen::Matrix3d t_factor = (Eigen::Matrix3d::Identity() - v_sum / nd).inverse() / nd;
  // The optimal translation for a rotation (paper, eq. 20).
  const auto translation_for = [&](const Eigen::Matrix3d& r) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < n; ++i) sum += (v[i] - Eigen::Matrix3d::Identity()) * (r * points[i]);
    return Eigen::Vector3d(t_factor * sum);
  };
  const auto object_space_error = [&](const Eigen::Matrix3d& r, const Eigen::Vector3d& t) {
    double e = 0;
    for (std::size_t i = 0; i < n; ++i) e += ((Eigen::Matrix3d::Identity() - v[i]) * (r * points[i] + t)).squaredNorm();
    return e;
  };

  Eigen::Matrix3d r;
  if (seed) {
    r = seed->rotation_matrix();
  } else {
    // Weak perspective: the image points at unit depth as the first targets.
    std::vector<Eigen::Vector3d> rays(n);
    for (std::size_t i = 0; i < n; ++i) rays[i] = Eigen::Vector3d(image[i].x(), image[i].y(), 1.0);
    r = best_rotation(points, rays);
  }
  Eigen::Vector3d t = translation_for(r);
  double error = object_space_error(r, t);
  constexpr int kMaxIterations = 500;
  std::vector<Eigen::Vector3d> q(n);
  for (int iteration = 0; iteration < kMaxIterations; ++iteration) {
    for (std::size_t i = 0; i < n; ++i) q[i] = v[i] * (r * points[i] + t);
    r = best_rotation(points, q);
    t = translation_for(r);
    const double new_error = object_space_error(r, t);
    const bool converged = std::abs(error - new_error) <= 1e-12 * error || new_error < 1e-30;
    error = new_error;
    if (converged) break;
  }
  if (!r.allFinite() || !t.allFinite()) {
    out.failure = "LHM diverged";
    return out;
  }
  out.ok = true;
  out.cam_from_part = Rigid3d(r, t);
  return out;
}

PnpSolution solve_ppnp(const std::vector<Eigen::Vector3d>& points, const std::vector<Eigen::Vector2d>& image,
                       const std::optional<Rigid3d>& seed) {
  PnpSolution out;
  const std::size_t n = points.size();
  if (n < 4) {
    out.failure = "PPnP needs at least 4 points, got " + std::to_string(n);
    return out;
  }
  const auto ni = static_cast<Eigen::Index>(n);
  // The authors' notation: P holds the image rays [u v 1] as rows, S the object
  // points; the model is S = Z P R + 1 c^T with Z the diagonal of depths.
  Eigen::MatrixXd p(ni, 3);
  Eigen::MatrixXd s(ni, 3);
  for (std::size_t i = 0; i < n; ++i) {
    p.row(static_cast<Eigen::Index>(i)) << image[i].x(), image[i].y(), 1.0;
    s.row(static_cast<Eigen::Index>(i)) = points[i].transpose();
  }
  Eigen::VectorXd z = Eigen::VectorXd::Zero(ni);
  if (seed) {
    for (std::size_t i = 0; i < n; ++i) z(static_cast<Eigen::Index>(i)) = std::max(0.0, (*seed * points[i]).z());
  }
  const Eigen::MatrixXd s_centred = s.rowwise() - s.colwise().mean();
  const Eigen::VectorXd p_norm2 = p.rowwise().squaredNorm();
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  Eigen::MatrixXd e_old = Eigen::MatrixXd::Constant(ni, 3, 1e3);
  // The iteration converges linearly, slowly when the depths start at zero; stop
  // when the residual matrix no longer moves at the scale of rounding.
  const double tolerance = 1e-14 * (1 + s.norm());
  constexpr int kMaxIterations = 20000;
  for (int iteration = 0; iteration < kMaxIterations; ++iteration) {
    const Eigen::Matrix3d m = p.transpose() * z.asDiagonal() * s_centred;
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
    d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant();
    r = svd.matrixU() * d * svd.matrixV().transpose();
    const Eigen::MatrixXd pr = p * r;
    c = (s - z.asDiagonal() * pr).colwise().mean().transpose();
    const Eigen::MatrixXd y = s.rowwise() - c.transpose();
    z = ((pr.cwiseProduct(y)).rowwise().sum().array() / p_norm2.array()).cwiseMax(0.0).matrix();
    const Eigen::MatrixXd e = y - z.asDiagonal() * pr;
    const double change = (e - e_old).norm();
    e_old = e;
    if (change < tolerance) break;
  }
  // Row i of the model reads s_i = R^T (z_i ray_i) + c, so point_in_cam = R (s_i - c).
  if (!r.allFinite() || !c.allFinite()) {
    out.failure = "PPnP diverged";
    return out;
  }
  out.ok = true;
  out.cam_from_part = Rigid3d(r, -r * c);
  return out;
}

}  // namespace thermocell
