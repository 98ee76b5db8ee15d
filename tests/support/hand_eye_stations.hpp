#pragma once

#include <cmath>
#include <random>
#include <vector>

#include "reconstruction/geometry/geometry.hpp"
#include "reconstruction/camera/handeye.hpp"

namespace thermocell::test {

// Stations around a target on the table, as a calibration run would take them:
// the camera looks at the target from 450-650 mm with the flange tilted +-25 deg.
inline std::vector<HandEyeStation> hand_eye_stations(const Rigid3d& flange_from_cam, const Rigid3d& base_from_target, int count,
                                     double noise_mm, double noise_deg, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> tilt(-25, 25), spin(-60, 60), distance(450, 650);
  std::normal_distribution<double> n_mm(0, noise_mm), n_rad(0, noise_deg * M_PI / 180);
  std::vector<HandEyeStation> out;
  for (int i = 0; i < count; ++i) {
    // Camera pose in the target frame: looking down at it from above.
    const Eigen::Matrix3d look = (Eigen::AngleAxisd(spin(rng) * M_PI / 180, Eigen::Vector3d::UnitZ()) *
                                  Eigen::AngleAxisd(tilt(rng) * M_PI / 180, Eigen::Vector3d::UnitX()) *
                                  Eigen::AngleAxisd(tilt(rng) * M_PI / 180, Eigen::Vector3d::UnitY()) *
                                  Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()))
                                     .toRotationMatrix();
    const Rigid3d target_from_cam(look, look * Eigen::Vector3d(0, 0, -distance(rng)));
    const Rigid3d base_from_flange = base_from_target * target_from_cam * flange_from_cam.inverse();
    const Eigen::Vector3d w(n_rad(rng), n_rad(rng), n_rad(rng));
    const Rigid3d measured_cam_from_target(
        Eigen::Matrix3d(rotation_from_vector(w) * target_from_cam.inverse().rotation_matrix()),
        target_from_cam.inverse().translation() + Eigen::Vector3d(n_mm(rng), n_mm(rng), n_mm(rng)));
    out.push_back({base_from_flange, measured_cam_from_target});
  }
  return out;
}


}  // namespace thermocell::test
