#pragma once

#include <Eigen/Core>
#include <optional>

namespace cv {
class Mat;
}

namespace thermocell {

// Pinhole intrinsics with Brown-Conrady distortion, the model of OpenCV and of
// Bouguet's toolbox. Pixel (0, 0) is the centre of the top-left pixel, u right, v down.
struct CameraIntrinsics {
  int width_px = 0, height_px = 0;
  double fx = 0, fy = 0;  // focal lengths, px
  double cx = 0, cy = 0;  // principal point, px
  double skew = 0;
  double k1 = 0, k2 = 0, k3 = 0;  // radial distortion
  double p1 = 0, p2 = 0;          // tangential distortion

  bool has_distortion() const { return k1 != 0 || k2 != 0 || p1 != 0 || p2 != 0 || k3 != 0; }
};

// Normalised image coordinates (x/z, y/z) to distorted normalised coordinates
// (OpenCV "Camera Calibration and 3D Reconstruction", distortion model).
Eigen::Vector2d distort_normalized(const CameraIntrinsics& camera, const Eigen::Vector2d& undistorted);
// d(distorted) / d(undistorted) at `undistorted`.
Eigen::Matrix2d distortion_jacobian(const CameraIntrinsics& camera, const Eigen::Vector2d& undistorted);
Eigen::Vector2d normalized_to_pixel(const CameraIntrinsics& camera, const Eigen::Vector2d& distorted);
Eigen::Vector2d pixel_to_normalized(const CameraIntrinsics& camera, const Eigen::Vector2d& pixel);

// A point in camera coordinates to its pixel, with distortion. The point must lie
// in front of the camera (z > 0).
Eigen::Vector2d project(const CameraIntrinsics& camera, const Eigen::Vector3d& point_in_cam);

// The undistorted normalised coordinates whose distorted projection is `pixel`,
// by Newton iteration until the reprojection is within 1e-6 px; empty when it does
// not converge (a pixel far outside the calibrated field of a strong lens).
std::optional<Eigen::Vector2d> undistort_pixel(const CameraIntrinsics& camera, const Eigen::Vector2d& pixel);

// Maps for cv::remap that turn a distorted image into the image an ideal pinhole
// camera with the same K would see (CV_32FC1 each, width x height).
void make_undistortion_maps(const CameraIntrinsics& camera, cv::Mat& map_u, cv::Mat& map_v);

}  // namespace thermocell
