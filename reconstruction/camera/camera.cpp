#include "reconstruction/camera/camera.hpp"

#include <Eigen/Dense>
#include <opencv2/core.hpp>

namespace thermocell {

Eigen::Vector2d distort_normalized(const CameraIntrinsics& c, const Eigen::Vector2d& p) {
  const double x = p.x();
  const double y = p.y();
  const double r2 = x * x + y * y;
  const double radial = 1 + r2 * (c.k1 + r2 * (c.k2 + r2 * c.k3));
  return {x * radial + 2 * c.p1 * x * y + c.p2 * (r2 + 2 * x * x),
          y * radial + c.p1 * (r2 + 2 * y * y) + 2 * c.p2 * x * y};
}

Eigen::Vector2d normalized_to_pixel(const CameraIntrinsics& c, const Eigen::Vector2d& d) {
  return {c.fx * d.x() + c.skew * d.y() + c.cx, c.fy * d.y() + c.cy};
}

Eigen::Vector2d pixel_to_normalized(const CameraIntrinsics& c, const Eigen::Vector2d& uv) {
  const double y = (uv.y() - c.cy) / c.fy;
  return {(uv.x() - c.cx - c.skew * y) / c.fx, y};
}

Eigen::Vector2d project(const CameraIntrinsics& camera, const Eigen::Vector3d& point_in_cam) {
  return normalized_to_pixel(camera, distort_normalized(camera, point_in_cam.head<2>() / point_in_cam.z()));
}

Eigen::Matrix2d distortion_jacobian(const CameraIntrinsics& c, const Eigen::Vector2d& p) {
  const double x = p.x();
  const double y = p.y();
  const double r2 = x * x + y * y;
  const double radial = 1 + r2 * (c.k1 + r2 * (c.k2 + r2 * c.k3));
  const double dradial_dr2 = c.k1 + r2 * (2 * c.k2 + 3 * r2 * c.k3);
  Eigen::Matrix2d j;
  j(0, 0) = radial + 2 * x * x * dradial_dr2 + 2 * c.p1 * y + 6 * c.p2 * x;
  j(0, 1) = 2 * x * y * dradial_dr2 + 2 * c.p1 * x + 2 * c.p2 * y;
  j(1, 0) = 2 * x * y * dradial_dr2 + 2 * c.p1 * x + 2 * c.p2 * y;
  j(1, 1) = radial + 2 * y * y * dradial_dr2 + 6 * c.p1 * y + 2 * c.p2 * x;
  return j;
}

std::optional<Eigen::Vector2d> undistort_pixel(const CameraIntrinsics& camera, const Eigen::Vector2d& pixel) {
  constexpr double kTolerancePx = 1e-6;
  constexpr int kMaxIterations = 50;
  const Eigen::Vector2d target = pixel_to_normalized(camera, pixel);
  if (!camera.has_distortion()) return target;
  const double px_per_unit = std::max(camera.fx, camera.fy);
  Eigen::Vector2d x = target;
  for (int i = 0; i < kMaxIterations; ++i) {
    const Eigen::Vector2d residual = distort_normalized(camera, x) - target;
    if (residual.norm() * px_per_unit < kTolerancePx) return x;
    const Eigen::Matrix2d j = distortion_jacobian(camera, x);
    if (std::abs(j.determinant()) < 1e-12) return std::nullopt;  // past the fold of the lens model
    x -= j.inverse() * residual;
  }
  return std::nullopt;
}

void make_undistortion_maps(const CameraIntrinsics& camera, cv::Mat& map_u, cv::Mat& map_v) {
  map_u.create(camera.height_px, camera.width_px, CV_32FC1);
  map_v.create(camera.height_px, camera.width_px, CV_32FC1);
  for (int v = 0; v < camera.height_px; ++v) {
    auto* row_u = map_u.ptr<float>(v);
    auto* row_v = map_v.ptr<float>(v);
    for (int u = 0; u < camera.width_px; ++u) {
      const Eigen::Vector2d ideal = pixel_to_normalized(camera, {u, v});
      const Eigen::Vector2d source = normalized_to_pixel(camera, distort_normalized(camera, ideal));
      row_u[u] = static_cast<float>(source.x());
      row_v[u] = static_cast<float>(source.y());
    }
  }
}

}  // namespace thermocell
