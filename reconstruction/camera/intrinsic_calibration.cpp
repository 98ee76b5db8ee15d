#include "reconstruction/camera/intrinsic_calibration.hpp"

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace thermocell {
namespace {

cv::Mat to_8bit(const cv::Mat& image) {
  if (image.channels() != 1) throw std::invalid_argument("calibrate_intrinsics: expected one-channel images");
  double lo = 0, hi = 0;
  cv::minMaxLoc(image, &lo, &hi);
  cv::Mat out;
  // Stretch to the full 8-bit range: thermal images use a few hundred counts of 16 bits.
  image.convertTo(out, CV_8U, hi > lo ? 255.0 / (hi - lo) : 1.0, hi > lo ? -lo * 255.0 / (hi - lo) : 0.0);
  return out;
}

}  // namespace

std::vector<cv::Point3f> circle_grid_points(const CircleGrid& grid) {
  std::vector<cv::Point3f> points;
  for (int r = 0; r < grid.rows; ++r) {
    for (int c = 0; c < grid.columns; ++c) {
      const double x = grid.asymmetric ? (2 * c + r % 2) * grid.spacing_mm / 2 : c * grid.spacing_mm;
      const double y = grid.asymmetric ? r * grid.spacing_mm / 2 : r * grid.spacing_mm;
      points.emplace_back(static_cast<float>(x), static_cast<float>(y), 0.0f);
    }
  }
  return points;
}

IntrinsicCalibration calibrate_intrinsics(const std::vector<cv::Mat>& images, const std::vector<std::string>& names,
                                          const CircleGrid& grid, bool estimate_k3) {
  IntrinsicCalibration out;
  if (images.empty()) {
    out.failure = "no calibration images";
    return out;
  }
  const cv::Size pattern(grid.columns, grid.rows);
  const int flags = grid.asymmetric ? cv::CALIB_CB_ASYMMETRIC_GRID : cv::CALIB_CB_SYMMETRIC_GRID;
  const std::vector<cv::Point3f> target = circle_grid_points(grid);
  std::vector<std::vector<cv::Point3f>> object_points;
  std::vector<std::vector<cv::Point2f>> image_points;
  std::vector<std::size_t> used;
  for (std::size_t i = 0; i < images.size(); ++i) {
    CalibrationImage record;
    record.name = i < names.size() ? names[i] : "image " + std::to_string(i);
    const cv::Mat gray = to_8bit(images[i]);
    std::vector<cv::Point2f> centres;
    // OpenCV's blob detector looks for dark dots; try the image as it is, then inverted.
    record.found = cv::findCirclesGrid(gray, pattern, centres, flags);
    if (!record.found) {
      record.found = cv::findCirclesGrid(255 - gray, pattern, centres, flags);
      record.inverted = record.found;
    }
    if (record.found) {
      object_points.push_back(target);
      image_points.push_back(centres);
      used.push_back(out.images.size());
    }
    out.images.push_back(record);
  }
  if (image_points.size() < 3) {
    out.failure = "the grid was found in " + std::to_string(image_points.size()) + " of " +
                  std::to_string(images.size()) + " images; calibration needs at least 3";
    return out;
  }
  const cv::Size size(images[0].cols, images[0].rows);
  cv::Mat k, distortion;
  std::vector<cv::Mat> rvecs, tvecs;
  const int calibration_flags = estimate_k3 ? 0 : cv::CALIB_FIX_K3;
  out.rms_px = cv::calibrateCamera(object_points, image_points, size, k, distortion, rvecs, tvecs, calibration_flags);
  for (std::size_t i = 0; i < used.size(); ++i) {
    std::vector<cv::Point2f> projected;
    cv::projectPoints(object_points[i], rvecs[i], tvecs[i], k, distortion, projected);
    double sum = 0;
    for (std::size_t p = 0; p < projected.size(); ++p) {
      const cv::Point2f d = projected[p] - image_points[i][p];
      sum += d.dot(d);
    }
    out.images[used[i]].rms_px = std::sqrt(sum / static_cast<double>(projected.size()));
  }
  CameraIntrinsics& c = out.camera;
  c.width_px = size.width;
  c.height_px = size.height;
  c.fx = k.at<double>(0, 0);
  c.fy = k.at<double>(1, 1);
  c.cx = k.at<double>(0, 2);
  c.cy = k.at<double>(1, 2);
  c.skew = k.at<double>(0, 1);
  c.k1 = distortion.at<double>(0);
  c.k2 = distortion.at<double>(1);
  c.p1 = distortion.at<double>(2);
  c.p2 = distortion.at<double>(3);
  c.k3 = distortion.total() > 4 ? distortion.at<double>(4) : 0.0;
  out.ok = true;
  return out;
}

}  // namespace thermocell
