#include <catch2/catch.hpp>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "reconstruction/camera/camera.hpp"
#include "tests/support/synthetic.hpp"

using namespace thermocell;

TEST_CASE("Projection matches OpenCV's projectPoints for the thesis lens", "[camera]") {
  const CameraIntrinsics camera = test::thesis_camera();
  const cv::Matx33d k(camera.fx, camera.skew, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
  const std::vector<double> dist = {camera.k1, camera.k2, camera.p1, camera.p2, camera.k3};
  std::vector<cv::Point3d> points;
  for (double x = -80; x <= 80; x += 20) {
    for (double y = -60; y <= 60; y += 20) points.emplace_back(x, y, 550);
  }
  std::vector<cv::Point2d> reference;
  cv::projectPoints(points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), k, dist, reference);
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector2d uv = project(camera, {points[i].x, points[i].y, points[i].z});
    CHECK((uv - Eigen::Vector2d(reference[i].x, reference[i].y)).norm() < 1e-9);
  }
}

TEST_CASE("Undistortion inverts the distortion to 1e-6 px over the whole image", "[camera]") {
  const CameraIntrinsics camera = test::thesis_camera();
  double worst = 0;
  for (int v = 0; v < camera.height_px; v += 16) {
    for (int u = 0; u < camera.width_px; u += 16) {
      const Eigen::Vector2d pixel(u + 0.25, v + 0.75);
      const auto normalized = undistort_pixel(camera, pixel);
      REQUIRE(normalized.has_value());
      const Eigen::Vector2d back = normalized_to_pixel(camera, distort_normalized(camera, *normalized));
      worst = std::max(worst, (back - pixel).norm());
    }
  }
  CHECK(worst < 1e-6);
  // The undistorted point differs from the naive K^-1 pixel: distortion is there.
  const auto corner = undistort_pixel(camera, {0, 0});
  CHECK((*corner - pixel_to_normalized(camera, {0, 0})).norm() * camera.fx > 1.0);
}

TEST_CASE("Undistortion maps point each ideal pixel at its distorted source", "[camera]") {
  const CameraIntrinsics camera = test::thesis_camera();
  cv::Mat map_u, map_v;
  make_undistortion_maps(camera, map_u, map_v);
  REQUIRE(map_u.rows == 512);
  REQUIRE(map_u.cols == 640);
  for (const auto& [u, v] : {std::pair{0, 0}, std::pair{639, 511}, std::pair{311, 250}, std::pair{100, 400}}) {
    const auto ideal = pixel_to_normalized(camera, Eigen::Vector2d(u, v));
    const Eigen::Vector2d source(map_u.at<float>(v, u), map_v.at<float>(v, u));
    const auto back = undistort_pixel(camera, source);
    REQUIRE(back.has_value());
    CHECK((*back - ideal).norm() * camera.fx < 1e-3);  // float maps: 1e-3 px
  }
}
