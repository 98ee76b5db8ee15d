#include <Eigen/Dense>
#include <cmath>
#include <sstream>

#include "reconstruction/camera/pnp.hpp"

namespace thermocell {

PnpSolution solve_dlt(const std::vector<Eigen::Vector3d>& points, const std::vector<Eigen::Vector2d>& image) {
  PnpSolution out;
  const std::size_t n = points.size();
  if (n < 6) {
    out.failure = "DLT needs at least 6 points, got " + std::to_string(n);
    return out;
  }
  const PlaneFit plane = fit_plane(points);
  if (plane.singular_value_ratio < kDltMinRatio) {
    std::ostringstream why;
    why << "DLT is ill-conditioned: the reference points are nearly coplanar (plane-fit singular value ratio "
        << plane.singular_value_ratio << " < " << kDltMinRatio << ", RMS distance " << plane.rms_distance_mm
        << " mm); use EPnP, LHM or PPnP";
    out.failure = why.str();
    return out;
  }

  // Hartley normalisation of both point sets.
  Eigen::Vector2d image_mean = Eigen::Vector2d::Zero();
  for (const auto& x : image) image_mean += x;
  image_mean /= static_cast<double>(n);
  double image_spread = 0;
  for (const auto& x : image) image_spread += (x - image_mean).norm();
  const double image_scale = std::sqrt(2.0) * static_cast<double>(n) / image_spread;
  double space_spread = 0;
  for (const auto& p : points) space_spread += (p - plane.centroid).norm();
  const double space_scale = std::sqrt(3.0) * static_cast<double>(n) / space_spread;

  Eigen::MatrixXd a(2 * n, 12);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d x = (image[i] - image_mean) * image_scale;
    Eigen::Vector4d p;
    p << (points[i] - plane.centroid) * space_scale, 1;
    const auto r = static_cast<Eigen::Index>(2 * i);
    a.row(r) << p.transpose(), Eigen::RowVector4d::Zero(), -x.x() * p.transpose();
    a.row(r + 1) << Eigen::RowVector4d::Zero(), p.transpose(), -x.y() * p.transpose();
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeFullV);
  const Eigen::VectorXd h = svd.matrixV().col(11);
  Eigen::Matrix<double, 3, 4> pn;
  pn << h.segment<4>(0).transpose(), h.segment<4>(4).transpose(), h.segment<4>(8).transpose();

  // Undo the normalisations: P = T_image^-1 Pn T_space.
  Eigen::Matrix3d t_image_inv = Eigen::Matrix3d::Identity();
  t_image_inv(0, 0) = t_image_inv(1, 1) = 1 / image_scale;
  t_image_inv.topRightCorner<2, 1>() = image_mean;
  Eigen::Matrix4d t_space = Eigen::Matrix4d::Identity();
  t_space.topLeftCorner<3, 3>() *= space_scale;
  t_space.topRightCorner<3, 1>() = -space_scale * plane.centroid;
  Eigen::Matrix<double, 3, 4> p = t_image_inv * pn * t_space;

  // P = s [R | t] with K = I. P and -P project alike; the one whose left block has
  // a positive determinant has s > 0 and so puts the points in front of the camera.
  if (p.leftCols<3>().determinant() < 0) p = -p;
  const Eigen::JacobiSVD<Eigen::Matrix3d> m_svd(p.leftCols<3>(), Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d r = m_svd.matrixU() * m_svd.matrixV().transpose();
  const Eigen::Vector3d t = p.col(3) / m_svd.singularValues().mean();
  out.ok = true;
  out.cam_from_part = Rigid3d(r, t);
  return out;
}

}  // namespace thermocell
