#pragma once

#include <cmath>
#include <functional>
#include <opencv2/core.hpp>
#include <optional>

#include "reconstruction/camera/camera.hpp"
#include "reconstruction/geometry/rigid.hpp"

// Synthetic field images: each pixel's ray through the true lens meets an analytic
// surface, and the image holds a known function of the point hit. Ground truth
// for the texturing tests and tools/bench texture.
namespace thermocell::test {

using SurfaceHit = std::function<std::optional<Eigen::Vector3d>(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction)>;

inline std::optional<Eigen::Vector3d> hit_plate(const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  if (std::abs(d.z()) < 1e-12) return std::nullopt;
  const double s = -o.z() / d.z();
  if (s <= 0) return std::nullopt;
  return o + s * d;
}

// The cylinder of make_cylinder_sector: axis along y through (0, 0, -radius), seen from outside.
inline SurfaceHit hit_cylinder(double radius) {
  return [radius](const Eigen::Vector3d& origin, const Eigen::Vector3d& d) -> std::optional<Eigen::Vector3d> {
    const Eigen::Vector3d o = origin + Eigen::Vector3d(0, 0, radius);
    const double a = d.x() * d.x() + d.z() * d.z();
    const double b = 2 * (o.x() * d.x() + o.z() * d.z());
    const double c = o.x() * o.x() + o.z() * o.z() - radius * radius;
    const double disc = b * b - 4 * a * c;
    if (disc < 0 || a < 1e-12) return std::nullopt;
    const double s = (-b - std::sqrt(disc)) / (2 * a);
    if (s <= 0) return std::nullopt;
    return origin + s * d;
  };
}

inline cv::Mat render_field(const CameraIntrinsics& camera, const Rigid3d& cam_from_part, const SurfaceHit& hit,
                            const std::function<float(const Eigen::Vector3d&)>& value) {
  cv::Mat image(camera.height_px, camera.width_px, CV_32FC1, cv::Scalar(std::nanf("")));
  const Rigid3d part_from_cam = cam_from_part.inverse();
  for (int v = 0; v < camera.height_px; ++v) {
    for (int u = 0; u < camera.width_px; ++u) {
      const auto ray = undistort_pixel(camera, Eigen::Vector2d(u, v));
      if (!ray) continue;
      const auto p = hit(part_from_cam.translation(), part_from_cam.rotation() * Eigen::Vector3d(ray->x(), ray->y(), 1));
      if (p) image.at<float>(v, u) = value(*p);
    }
  }
  return image;
}

// A camera `standoff` mm above `target` on the plate, looking straight down (x right, y down in the image).
inline Rigid3d camera_above(const Eigen::Vector3d& target, double standoff) {
  Eigen::Matrix3d part_r_cam;
  part_r_cam << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  return Rigid3d(part_r_cam, target + Eigen::Vector3d(0, 0, standoff)).inverse();
}

}  // namespace thermocell::test
