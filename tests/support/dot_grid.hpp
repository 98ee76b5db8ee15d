#pragma once

#include <opencv2/core.hpp>
#include <cmath>
#include <random>
#include <vector>

#include "reconstruction/camera/camera.hpp"
#include "reconstruction/camera/intrinsic_calibration.hpp"
#include "reconstruction/geometry/rigid.hpp"

namespace thermocell::test {

// Renders the dot grid as the camera sees it: each pixel's ray (through the true
// lens) meets the target plane, and a 2x2 supersample decides dot or background.
inline cv::Mat render_dot_grid(const CameraIntrinsics& camera, const CircleGrid& grid, double dot_radius_mm,
               const Rigid3d& cam_from_target, bool bright_dots, std::mt19937_64& rng) {
  const auto centres = circle_grid_points(grid);
  const Rigid3d target_from_cam = cam_from_target.inverse();
  const Eigen::Vector3d normal_in_cam = cam_from_target.rotation() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d origin_in_cam = cam_from_target.translation();
  std::normal_distribution<double> noise(0, 2.0);
  cv::Mat image(camera.height_px, camera.width_px, CV_16UC1);
  for (int v = 0; v < camera.height_px; ++v) {
    for (int u = 0; u < camera.width_px; ++u) {
      int inside = 0;
      for (const double du : {-0.25, 0.25}) {
        for (const double dv : {-0.25, 0.25}) {
          const auto ray = undistort_pixel(camera, {u + du, v + dv});
          if (!ray) continue;
          const Eigen::Vector3d d(ray->x(), ray->y(), 1);
          const Eigen::Vector3d hit = target_from_cam * (normal_in_cam.dot(origin_in_cam) / normal_in_cam.dot(d) * d);
          // The nearest dot of a symmetric grid by rounding; an asymmetric one is searched.
          if (!grid.asymmetric) {
            const double c = std::round(hit.x() / grid.spacing_mm), r = std::round(hit.y() / grid.spacing_mm);
            if (c >= 0 && r >= 0 && c < grid.columns && r < grid.rows &&
                (hit.head<2>() - grid.spacing_mm * Eigen::Vector2d(c, r)).squaredNorm() < dot_radius_mm * dot_radius_mm) {
              ++inside;
            }
            continue;
          }
          for (const auto& c : centres) {
            if ((hit.head<2>() - Eigen::Vector2d(c.x, c.y)).squaredNorm() < dot_radius_mm * dot_radius_mm) {
              ++inside;
              break;
            }
          }
        }
      }
      const double dot = inside / 4.0;
      const double level = bright_dots ? 1000 + 400 * dot : 1400 - 400 * dot;
      image.at<std::uint16_t>(v, u) = static_cast<std::uint16_t>(level + noise(rng));
    }
  }
  return image;
}


// Views of a 7 x 6 grid of 20 mm (120 x 100 mm) from 540-600 mm, tilted up to
// 20 deg, centred near the optical axis so that the grid stays in the image.
inline std::vector<Rigid3d> calibration_views(int count, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> tilt(-0.35, 0.35), shift(-10, 10), depth(540, 600);
  std::vector<Rigid3d> views;
  for (int i = 0; i < count; ++i) {
    const Eigen::Matrix3d r = (Eigen::AngleAxisd(tilt(rng), Eigen::Vector3d::UnitX()) *
                               Eigen::AngleAxisd(tilt(rng), Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(0.5 * tilt(rng), Eigen::Vector3d::UnitZ()))
                                  .toRotationMatrix();
    const Eigen::Vector3d centre_in_cam(shift(rng), shift(rng), depth(rng));
    views.emplace_back(r, centre_in_cam - r * Eigen::Vector3d(60, 50, 0));
  }
  return views;
}

}  // namespace thermocell::test
