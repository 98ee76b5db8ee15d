#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "reconstruction/camera/camera.hpp"

namespace thermocell {

// A dot pattern: `columns` x `rows` dots `spacing_mm` apart (OpenCV's layouts: an
// asymmetric grid shifts every other row by half a spacing).
struct CircleGrid {
  int columns = 0, rows = 0;
  double spacing_mm = 0;
  bool asymmetric = false;
};

struct CalibrationImage {
  std::string name;
  bool found = false;
  bool inverted = false;  // the dots were brighter than the background (thermal amplitude images)
  double rms_px = 0;
};

struct IntrinsicCalibration {
  bool ok = false;
  std::string failure;
  CameraIntrinsics camera;
  double rms_px = 0;
  std::vector<CalibrationImage> images;
};

// Finds the grid in each image (8- or 16-bit, one channel), dark dots on a light
// background or the reverse, and calibrates K and Brown-Conrady distortion with
// OpenCV (Zhang's method with LM refinement). k3 is held at 0 unless asked for:
// with a 20 deg optic it only fits noise.
IntrinsicCalibration calibrate_intrinsics(const std::vector<cv::Mat>& images, const std::vector<std::string>& names,
                                          const CircleGrid& grid, bool estimate_k3 = false);

// The grid's dot centres in target coordinates (z = 0), in OpenCV's order.
std::vector<cv::Point3f> circle_grid_points(const CircleGrid& grid);

}  // namespace thermocell
