#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>

#include "reconstruction/geometry/rigid.hpp"

using thermocell::Rigid3d;

namespace {

Rigid3d rotation_about_z(double angle, const Eigen::Vector3d& t) {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ())), t);
}

}  // namespace

TEST_CASE("Rigid3d maps points as its name says", "[rigid]") {
  // cam_from_part: a quarter turn about z, then 100 mm along x.
  const Rigid3d cam_from_part = rotation_about_z(std::numbers::pi / 2, {100, 0, 0});
  const Eigen::Vector3d point_in_part(10, 0, 5);
  const Eigen::Vector3d point_in_cam = cam_from_part * point_in_part;
  // Hand-computed: Rz(90) (10, 0, 5) = (0, 10, 5); plus (100, 0, 0).
  CHECK(point_in_cam.x() == Approx(100).margin(1e-12));
  CHECK(point_in_cam.y() == Approx(10).margin(1e-12));
  CHECK(point_in_cam.z() == Approx(5).margin(1e-12));
  const Eigen::Vector3d back = cam_from_part.inverse() * point_in_cam;
  CHECK((back - point_in_part).norm() < 1e-12);
}

TEST_CASE("Rigid3d composes like the frames read", "[rigid]") {
  const Rigid3d base_from_flange = rotation_about_z(0.3, {1000, 200, 800});
  const Rigid3d flange_from_cam = rotation_about_z(-1.1, {17, 38, 705});
  const Rigid3d base_from_cam = base_from_flange * flange_from_cam;
  const Eigen::Vector3d p_cam(1, 2, 550);
  CHECK((base_from_cam * p_cam - base_from_flange * (flange_from_cam * p_cam)).norm() < 1e-9);
  CHECK((base_from_cam.matrix() - base_from_flange.matrix() * flange_from_cam.matrix()).norm() < 1e-9);
  CHECK(thermocell::rotation_angle_between(base_from_cam, base_from_flange) == Approx(1.1).epsilon(1e-12));
}

TEST_CASE("Rigid3d::from_matrix refuses what is not rigid", "[rigid]") {
  Eigen::Matrix4d scaled = Eigen::Matrix4d::Identity();
  scaled(0, 0) = 1.01;
  CHECK_THROWS_WITH(Rigid3d::from_matrix(scaled), Catch::Contains("not a rotation"));
  Eigen::Matrix4d mirrored = Eigen::Matrix4d::Identity();
  mirrored(2, 2) = -1;
  CHECK_THROWS_WITH(Rigid3d::from_matrix(mirrored), Catch::Contains("det = -1"));
  Eigen::Matrix4d projective = Eigen::Matrix4d::Identity();
  projective(3, 0) = 0.5;
  CHECK_THROWS_WITH(Rigid3d::from_matrix(projective), Catch::Contains("last row"));
  const Rigid3d t = rotation_about_z(0.7, {1, 2, 3});
  CHECK((Rigid3d::from_matrix(t.matrix()).matrix() - t.matrix()).norm() < 1e-12);
}
