#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>
#include <random>

#include "reconstruction/geometry/frames.hpp"

using thermocell::from_kuka;
using thermocell::KukaPose;
using thermocell::Rigid3d;
using thermocell::to_kuka;

namespace {

constexpr double kRad = std::numbers::pi / 180.0;

// The closed form of Rz(A) Ry(B) Rx(C), written out by hand.
Eigen::Matrix3d hand_computed(double a_deg, double b_deg, double c_deg) {
  const double ca = std::cos(a_deg * kRad), sa = std::sin(a_deg * kRad);
  const double cb = std::cos(b_deg * kRad), sb = std::sin(b_deg * kRad);
  const double cc = std::cos(c_deg * kRad), sc = std::sin(c_deg * kRad);
  Eigen::Matrix3d r;
  r << ca * cb, ca * sb * sc - sa * cc, ca * sb * cc + sa * sc,  //
      sa * cb, sa * sb * sc + ca * cc, sa * sb * cc - ca * sc,   //
      -sb, cb * sc, cb * cc;
  return r;
}

}  // namespace

TEST_CASE("KUKA A, B, C are rotations about Z, then Y, then X", "[frames]") {
  Eigen::Matrix3d a90;
  a90 << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  CHECK((from_kuka({0, 0, 0, 90, 0, 0}).rotation_matrix() - a90).norm() < 1e-15);
  Eigen::Matrix3d b90;
  b90 << 0, 0, 1, 0, 1, 0, -1, 0, 0;
  CHECK((from_kuka({0, 0, 0, 0, 90, 0}).rotation_matrix() - b90).norm() < 1e-15);
  Eigen::Matrix3d c90;
  c90 << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  CHECK((from_kuka({0, 0, 0, 0, 0, 90}).rotation_matrix() - c90).norm() < 1e-15);
  // Rz(90) Rx(90), multiplied out on paper.
  Eigen::Matrix3d a90_c90;
  a90_c90 << 0, 0, 1, 1, 0, 0, 0, 1, 0;
  CHECK((from_kuka({0, 0, 0, 90, 0, 90}).rotation_matrix() - a90_c90).norm() < 1e-15);
}

TEST_CASE("KUKA frames match the closed-form matrix, thesis hand-eye included", "[frames]") {
  const KukaPose hand_eye{17.711, 38.240, 705.076, 150.584, -0.236, -35.485};
  const Rigid3d t = from_kuka(hand_eye);
  CHECK((t.rotation_matrix() - hand_computed(150.584, -0.236, -35.485)).norm() < 1e-14);
  CHECK((t.translation() - Eigen::Vector3d(17.711, 38.240, 705.076)).norm() == 0.0);
  const KukaPose back = to_kuka(t);
  CHECK(back.a_deg == Approx(150.584).margin(1e-10));
  CHECK(back.b_deg == Approx(-0.236).margin(1e-10));
  CHECK(back.c_deg == Approx(-35.485).margin(1e-10));
}

TEST_CASE("KUKA conversion round-trips to 1e-12 everywhere, gimbal lock included", "[frames]") {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> angle(-180, 180);
  std::uniform_real_distribution<double> tilt(-90, 90);
  std::uniform_real_distribution<double> length(-3000, 3000);
  std::vector<KukaPose> poses;
  for (int i = 0; i < 2000; ++i) poses.push_back({length(rng), length(rng), length(rng), angle(rng), tilt(rng), angle(rng)});
  for (double b : {90.0, -90.0, 90.0 - 1e-7, -90.0 + 1e-7, 89.9999, 0.0, 180.0}) {
    poses.push_back({100, 200, 300, 37.5, b, -120.25});
  }
  for (const KukaPose& p : poses) {
    const Rigid3d t = from_kuka(p);
    const KukaPose k = to_kuka(t);
    CHECK(k.b_deg >= -90.0);
    CHECK(k.b_deg <= 90.0);
    CHECK(k.a_deg > -180.0);
    CHECK(k.a_deg <= 180.0);
    CHECK(k.c_deg > -180.0);
    CHECK(k.c_deg <= 180.0);
    const Rigid3d again = from_kuka(k);
    CHECK((again.rotation_matrix() - t.rotation_matrix()).cwiseAbs().maxCoeff() < 1e-12);
    CHECK((again.translation() - t.translation()).norm() == 0.0);
  }
}

TEST_CASE("At B = +-90 deg the KUKA angles put the whole turn in A", "[frames]") {
  // B = +90: only A - C is defined; with C = 0, A must equal A - C of the input.
  const KukaPose up = to_kuka(from_kuka({0, 0, 0, 40, 90, 15}));
  CHECK(up.b_deg == Approx(90).margin(1e-12));
  CHECK(up.c_deg == 0.0);
  CHECK(up.a_deg == Approx(25).margin(1e-9));
  // B = -90: A + C is defined.
  const KukaPose down = to_kuka(from_kuka({0, 0, 0, 40, -90, 15}));
  CHECK(down.b_deg == Approx(-90).margin(1e-12));
  CHECK(down.c_deg == 0.0);
  CHECK(down.a_deg == Approx(55).margin(1e-9));
}
