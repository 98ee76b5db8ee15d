#include <catch2/catch.hpp>

#include <random>

#include "reconstruction/intrinsic_calibration.hpp"
#include "reconstruction/rigid.hpp"
#include "tests/support/synthetic.hpp"

using namespace thermocell;

namespace {

// Renders the dot grid as the camera sees it: each pixel's ray (through the true
// lens) meets the target plane, and a 2x2 supersample decides dot or background.
cv::Mat render(const CameraIntrinsics& camera, const CircleGrid& grid, double dot_radius_mm,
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

}  // namespace

TEST_CASE("Intrinsic calibration on rendered dot grids recovers the thesis camera", "[calibration]") {
  std::mt19937_64 rng(4);
  const CameraIntrinsics truth = test::thesis_camera();
  const CircleGrid grid{7, 6, 20, false};
  std::vector<cv::Mat> images;
  std::vector<std::string> names;
  std::uniform_real_distribution<double> tilt(-0.35, 0.35), shift(-10, 10), depth(540, 600);
  for (int i = 0; i < 10; ++i) {
    const Eigen::Matrix3d r = (Eigen::AngleAxisd(tilt(rng), Eigen::Vector3d::UnitX()) *
                               Eigen::AngleAxisd(tilt(rng), Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(0.5 * tilt(rng), Eigen::Vector3d::UnitZ()))
                                  .toRotationMatrix();
    // Centre the grid (60 x 50 mm from its first dot) on the optical axis.
    const Eigen::Vector3d centre_in_cam(shift(rng), shift(rng), depth(rng));
    const Rigid3d cam_from_target(r, centre_in_cam - r * Eigen::Vector3d(60, 50, 0));
    // Half the images have bright dots, as thermal amplitude images of a dot plate do.
    images.push_back(render(truth, grid, 4.5, cam_from_target, i % 2 == 0, rng));
    names.push_back("view" + std::to_string(i));
  }
  const IntrinsicCalibration result = calibrate_intrinsics(images, names, grid);
  REQUIRE(result.ok);
  int inverted = 0;
  for (const auto& image : result.images) {
    CHECK(image.found);
    CHECK(image.rms_px < 0.3);
    inverted += image.inverted ? 1 : 0;
  }
  CHECK(inverted == 5);
  CHECK(result.rms_px < 0.3);
  CHECK(result.camera.fx == Approx(truth.fx).epsilon(0.01));
  CHECK(result.camera.fy == Approx(truth.fy).epsilon(0.01));
  CHECK(std::abs(result.camera.cx - truth.cx) < 10);
  CHECK(std::abs(result.camera.cy - truth.cy) < 10);
  // Coefficients trade off against each other; what matters is where points land.
  double worst = 0;
  for (double x = -80; x <= 80; x += 10) {
    for (double y = -65; y <= 65; y += 10) {
      worst = std::max(worst, (project(result.camera, {x, y, 550}) - project(truth, {x, y, 550})).norm());
    }
  }
  CHECK(worst < 1.0);
}

TEST_CASE("Intrinsic calibration says why it cannot calibrate", "[calibration]") {
  const std::vector<cv::Mat> blank(4, cv::Mat(512, 640, CV_16UC1, cv::Scalar(1000)));
  const IntrinsicCalibration r = calibrate_intrinsics(blank, {}, CircleGrid{7, 6, 20, false});
  CHECK_FALSE(r.ok);
  CHECK(r.failure == "the grid was found in 0 of 4 images; calibration needs at least 3");
}
