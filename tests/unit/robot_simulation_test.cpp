#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>

#include "reconstruction/geometry/frames.hpp"
#include "sim/robot/robot_simulator.hpp"

using namespace thermocell;

TEST_CASE("Robot simulator: a trapezoidal move starts and ends at rest and never exceeds its speed", "[sim][robot]") {
  config::RobotSimulation limits;
  limits.max_speed_mm_s = 1000;
  limits.max_accel_mm_s2 = 2000;
  const Rigid3d from = from_kuka({1000, 0, 1000, 180, 0, 180});
  const Rigid3d to = from_kuka({1600, 0, 1000, 170, 0, 180});
  const sim::TrapezoidMove move(from, to, 0.5, limits);  // 500 mm/s
  // 600 mm at 500 mm/s with 0.25 s ramps: 1.2 s cruise-equivalent + 0.25 s.
  CHECK(move.duration_s() == Approx(600.0 / 500 + 500.0 / 2000));
  CHECK((move.at(0).translation() - from.translation()).norm() < 1e-9);
  CHECK((move.at(move.duration_s()).translation() - to.translation()).norm() < 1e-9);
  CHECK(rotation_angle_between(move.at(move.duration_s()), to) < 1e-9);
  CHECK((move.at(10).translation() - to.translation()).norm() < 1e-9);  // clamped after the end
  double max_speed = 0, last_x = from.translation().x();
  const double dt = 1e-3;
  for (double t = dt; t <= move.duration_s(); t += dt) {
    const double x = move.at(t).translation().x();
    CHECK(x >= last_x - 1e-9);  // monotonic: no overshoot
    max_speed = std::max(max_speed, (x - last_x) / dt);
    last_x = x;
  }
  CHECK(max_speed <= 500 * 1.001);
  CHECK(max_speed >= 500 * 0.99);
  // Slow at both ends: the first and last millisecond move far less than cruise.
  CHECK((move.at(dt).translation() - from.translation()).norm() < 0.01);
  // A pure rotation takes the rotation limit.
  const sim::TrapezoidMove turn(from, from_kuka({1000, 0, 1000, 120, 0, 180}), 1.0, limits);
  CHECK(turn.duration_s() == Approx(60.0 / limits.max_rotation_deg_s));
}

TEST_CASE("Robot simulator: the absolute error stays within the thesis' magnitudes and varies smoothly", "[sim][robot]") {
  const config::RobotErrorModel model;  // 0.5-2.6 mm, 0.05 deg, 0.25 mm/h
  const sim::RobotErrorField field(model, 7);
  double min_mm = 1e9, max_mm = 0, max_deg = 0;
  for (double x = 500; x <= 2500; x += 100) {
    for (double y = -1000; y <= 1000; y += 100) {
      const Rigid3d reported = from_kuka({x, y, 1200, 180, 0, 180});
      const Rigid3d truth = field.error_at(reported, 0) * reported;
      const double mm = (truth.translation() - reported.translation()).norm();
      min_mm = std::min(min_mm, mm);
      max_mm = std::max(max_mm, mm);
      max_deg = std::max(max_deg, rotation_angle_between(truth, reported) * 180 / std::numbers::pi);
      // Neighbouring poses 1 mm apart: the error differs by a tiny fraction of a mm.
      const Rigid3d next = from_kuka({x + 1, y, 1200, 180, 0, 180});
      const double next_mm = ((field.error_at(next, 0) * next).translation() - next.translation()).norm();
      CHECK(std::abs(next_mm - mm) < 0.02);
    }
  }
  CHECK(min_mm >= model.position_error_min_mm - 1e-9);
  CHECK(max_mm <= model.position_error_max_mm + 1e-9);
  CHECK(max_mm - min_mm > 1.0);  // pose-dependent, not a constant offset
  CHECK(max_deg <= model.orientation_error_deg + 1e-9);
  CHECK(max_deg > 0.01);
  // Thermal drift: five hours add about 1.25 mm along one direction.
  const Rigid3d reported = from_kuka({1500, 0, 1200, 180, 0, 180});
  const Eigen::Vector3d cold = (field.error_at(reported, 0) * reported).translation();
  const Eigen::Vector3d warm = (field.error_at(reported, 5) * reported).translation();
  CHECK((warm - cold).norm() == Approx(5 * model.thermal_drift_mm_per_h).epsilon(1e-6));
  // The same seed gives the same robot; another seed another one.
  const sim::RobotErrorField again(model, 7), other(model, 8);
  CHECK((again.error_at(reported, 0).translation() - field.error_at(reported, 0).translation()).norm() < 1e-12);
  CHECK((other.error_at(reported, 0).translation() - field.error_at(reported, 0).translation()).norm() > 1e-3);
}
