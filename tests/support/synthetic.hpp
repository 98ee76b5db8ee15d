#pragma once

#include <Eigen/Geometry>
#include <random>
#include <vector>

#include "reconstruction/camera/camera.hpp"
#include "reconstruction/geometry/frames.hpp"
#include "reconstruction/geometry/rigid.hpp"

// Ground-truth scenes shared by the geometry tests and the benchmarks.
namespace thermocell::test {

inline CameraIntrinsics thesis_camera() {
  CameraIntrinsics c;
  c.width_px = 640;
  c.height_px = 512;
  c.fx = 1972.26;
  c.fy = 1967.29;
  c.cx = 311.07;
  c.cy = 250.61;
  c.k1 = -0.25504;
  c.k2 = -3.90877;
  c.p1 = 0.00015;
  c.p2 = -0.00021;
  return c;
}

// The camera of the EPnP paper's synthetic protocol: 640 x 480, f = 800, no distortion.
inline CameraIntrinsics epnp_protocol_camera() {
  CameraIntrinsics c;
  c.width_px = 640;
  c.height_px = 480;
  c.fx = c.fy = 800;
  c.cx = 320;
  c.cy = 240;
  return c;
}

inline Eigen::Matrix3d random_rotation(std::mt19937_64& rng) {
  std::normal_distribution<double> g(0, 1);
  Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
  return q.normalized().toRotationMatrix();
}

// A point of the 4 m diameter demo cylinder (config/plans/demo.yaml): arc length s
// along x, axial position y; the crest is z = 0 with normal +z.
inline Eigen::Vector3d cylinder_point(double s_mm, double y_mm, double radius_mm = 2000) {
  const double theta = s_mm / radius_mm;
  return {radius_mm * std::sin(theta), y_mm, radius_mm * std::cos(theta) - radius_mm};
}

// The camera 550 mm above the cylinder at (s, y), looking along the inward normal,
// tilted by small random angles as a robot would be.
inline Rigid3d field_camera(double s_mm, double y_mm, double tilt_deg, std::mt19937_64& rng, double standoff = 550) {
  const double theta = s_mm / 2000;
  const Eigen::Vector3d normal(std::sin(theta), 0, std::cos(theta));
  const Eigen::Vector3d x_axis(std::cos(theta), 0, -std::sin(theta));
  Eigen::Matrix3d part_r_cam;
  part_r_cam << x_axis, Eigen::Vector3d(0, -1, 0), -normal;
  std::uniform_real_distribution<double> tilt(-tilt_deg, tilt_deg);
  const Eigen::Matrix3d wobble = (Eigen::AngleAxisd(tilt(rng) * M_PI / 180, Eigen::Vector3d::UnitX()) *
                                  Eigen::AngleAxisd(tilt(rng) * M_PI / 180, Eigen::Vector3d::UnitY()))
                                     .toRotationMatrix();
  const Rigid3d part_from_cam(part_r_cam * wobble, cylinder_point(s_mm, y_mm) + standoff * normal);
  return part_from_cam.inverse();
}

// The nine reference points of a field, as in the demo plan.
inline std::vector<Eigen::Vector3d> field_points(double s_mm, double y_mm) {
  std::vector<Eigen::Vector3d> points;
  for (double dy : {-54.0, 0.0, 54.0}) {
    for (double ds : {-68.0, 0.0, 68.0}) points.push_back(cylinder_point(s_mm + ds, y_mm + dy));
  }
  return points;
}

}  // namespace thermocell::test
