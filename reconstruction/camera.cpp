#include "reconstruction/camera.hpp"

namespace thermocell {

Eigen::Matrix3d CameraIntrinsics::k_matrix() const {
  Eigen::Matrix3d k;
  k << fx, skew, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

}  // namespace thermocell
