#include <catch2/catch.hpp>

#include <random>

#include "reconstruction/camera/intrinsic_calibration.hpp"
#include "reconstruction/geometry/rigid.hpp"
#include "tests/support/dot_grid.hpp"
#include "tests/support/synthetic.hpp"

using namespace thermocell;


TEST_CASE("Intrinsic calibration on rendered dot grids recovers the thesis camera", "[calibration]") {
  std::mt19937_64 rng(4);
  const CameraIntrinsics truth = test::thesis_camera();
  const CircleGrid grid{7, 6, 20, false};
  std::vector<cv::Mat> images;
  std::vector<std::string> names;
  const auto views = test::calibration_views(10, rng);
  for (std::size_t i = 0; i < views.size(); ++i) {
    // Half the images have bright dots, as thermal amplitude images of a dot plate do.
    images.push_back(test::render_dot_grid(truth, grid, 4.5, views[i], i % 2 == 0, rng));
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
