#pragma once

#include <Eigen/Core>

namespace thermocell {

// Pinhole intrinsics with Brown-Conrady distortion, the model of OpenCV and of
// Bouguet's toolbox. Pixel (0, 0) is the centre of the top-left pixel, u right, v down.
struct CameraIntrinsics {
  int width_px = 0;
  int height_px = 0;
  double fx = 0;
  double fy = 0;
  double cx = 0;
  double cy = 0;
  double skew = 0;
  double k1 = 0;
  double k2 = 0;
  double p1 = 0;
  double p2 = 0;
  double k3 = 0;

  Eigen::Matrix3d k_matrix() const;
};

}  // namespace thermocell
