// The pose-method policy against a known true pose: the thesis camera over a
// cylinder field, the robot's pose off by a few millimetres.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "reconstruction/camera/pose_selection.hpp"
#include "tests/support/synthetic.hpp"

using namespace thermocell;

namespace {

struct Field {
  Field() {
    std::mt19937_64 rng(7);
    truth = test::field_camera(100, 50, 3, rng);
    robot = Rigid3d(truth.rotation(), truth.translation() + Eigen::Vector3d(2.0, -1.5, 1.0));
    points = test::field_points(100, 50);
    for (std::size_t i = 0; i < points.size(); ++i) {
      spots.push_back({static_cast<int>(i), points[i], project(camera, truth * points[i])});
    }
  }
  CameraIntrinsics camera = test::thesis_camera();
  Rigid3d truth, robot;
  std::vector<Eigen::Vector3d> points;
  std::vector<PnpCorrespondence> spots;
};

}  // namespace

TEST_CASE("Pose selection: PnP from nine exact spots lands on the true pose, the robot's disagreement measured", "[pose]") {
  const Field f;
  const PoseSelection s = select_pose(PoseMethod::Pnp, f.camera, f.robot, f.spots, f.points);
  CHECK(s.method == PoseMethod::Pnp);
  CHECK(s.problem.empty());
  CHECK(mapping_error(f.truth, s.cam_from_part, f.points).max_mm < 0.01);
  REQUIRE(s.robot_vs_pnp);
  // The robot's 2.7 mm offset is mostly along the surface: what it moves a pixel's spot on the part.
  CHECK(s.robot_vs_pnp->mean_mm > 1.5);
  CHECK(s.robot_vs_pnp->mean_mm < 3.5);
}

TEST_CASE("Pose selection: too few spots or a bad residual fall back to the robot, saying why", "[pose]") {
  Field f;
  const std::vector<PnpCorrespondence> three(f.spots.begin(), f.spots.begin() + 3);
  const PoseSelection few = select_pose(PoseMethod::Pnp, f.camera, f.robot, three, f.points);
  CHECK(few.method == PoseMethod::Robot);
  CHECK_THAT(few.problem, Catch::Contains("only 3 spots"));
  CHECK((few.cam_from_part.translation() - f.robot.translation()).norm() < 1e-12);

  for (std::size_t i = 0; i < f.spots.size(); ++i) f.spots[i].pixel += Eigen::Vector2d(i % 2 == 0 ? 9.0 : -9.0, i % 3 == 0 ? 8.0 : -7.0);
  const PoseSelection noisy = select_pose(PoseMethod::Pnp, f.camera, f.robot, f.spots, f.points);
  CHECK(noisy.method == PoseMethod::Robot);
  CHECK_FALSE(noisy.problem.empty());
}

TEST_CASE("Pose selection: the hybrid method refines the robot pose with three spots", "[pose]") {
  const Field f;
  const std::vector<PnpCorrespondence> three = {f.spots[0], f.spots[4], f.spots[8]};
  const PoseSelection s = select_pose(PoseMethod::Hybrid, f.camera, f.robot, three, f.points);
  CHECK(s.method == PoseMethod::Hybrid);
  CHECK(mapping_error(f.truth, s.cam_from_part, f.points).mean_mm <
        mapping_error(f.truth, f.robot, f.points).mean_mm / 4);
  const PoseSelection robot = select_pose(PoseMethod::Robot, f.camera, f.robot, f.spots, f.points);
  CHECK(robot.method == PoseMethod::Robot);
  CHECK(robot.problem.empty());
}

TEST_CASE("Pose selection: without laser points, the evaluation points lie in view at the stand-off", "[pose]") {
  const Field f;
  CHECK(evaluation_points(f.points, Mesh{}, f.truth).size() == f.points.size());
  Mesh mesh;
  for (const auto& p : f.points) mesh.vertices.push_back(p.cast<float>());
  const auto points = evaluation_points({}, mesh, f.truth);
  REQUIRE(points.size() == 5);
  double nearest = 1e9;
  const Eigen::Vector3d centre = f.truth.inverse().translation();
  for (const auto& p : f.points) nearest = std::min(nearest, (p - centre).norm());
  for (const auto& p : points) {
    const Eigen::Vector3d in_cam = f.truth * p;
    CHECK(in_cam.z() == Approx(nearest).epsilon(1e-4));
    const Eigen::Vector2d px = project(f.camera, in_cam);
    CHECK(px.x() >= 0);
    CHECK(px.x() < f.camera.width_px);
    CHECK(px.y() >= 0);
    CHECK(px.y() < f.camera.height_px);
  }
}

TEST_CASE("Pose selection: a field's phase is referred to the median of what it sees, wrapped", "[pose]") {
  cv::Mat phase(20, 20, CV_32FC1, cv::Scalar(3.0f));
  phase.at<float>(5, 5) = -3.0f;  // 6 rad from the rest: wraps to about +0.28 from it
  std::vector<VisibleVertex> visible;
  for (std::uint32_t i = 0; i < 70; ++i) visible.push_back({i, static_cast<float>(i % 20), static_cast<float>(i / 20 + 8), 500, 1});
  const auto offset = reference_phase(phase, visible);
  REQUIRE(offset);
  CHECK(*offset == Approx(3.0f));
  CHECK(phase.at<float>(10, 10) == Approx(0.0f).margin(1e-6));
  CHECK(phase.at<float>(5, 5) == Approx(-6.0 + 2 * M_PI).margin(1e-5));
  cv::Mat empty(4, 4, CV_32FC1, cv::Scalar(std::nanf("")));
  CHECK_FALSE(reference_phase(empty, visible));
}

// The sound area's phase at the wrap, as a lock-in run's timing can put it: its
// pixels alternate between just under +pi and just over -pi.
TEST_CASE("Pose selection: a field whose phase lies across the wrap is referred to it, not to a point between", "[pose]") {
  cv::Mat phase(40, 40, CV_32FC1);
  for (int y = 0; y < phase.rows; ++y) {
    for (int x = 0; x < phase.cols; ++x) phase.at<float>(y, x) = (x + y) % 2 == 0 ? 3.10f : -3.12f;
  }
  // A defect in view, 0.8 rad ahead of the sound area.
  for (int y = 5; y < 15; ++y) {
    for (int x = 5; x < 15; ++x) phase.at<float>(y, x) = static_cast<float>(std::remainder(3.10 + 0.8, 2 * M_PI));
  }
  std::vector<VisibleVertex> visible;  // between the pixels: every sample interpolated
  for (std::uint32_t i = 0; i < 38 * 38; ++i) visible.push_back({i, static_cast<float>(i % 38) + 0.5f, static_cast<float>(i / 38) + 0.5f, 500, 1});
  const auto offset = reference_phase(phase, visible);
  REQUIRE(offset);
  const double sound = std::atan2(std::sin(3.10) + std::sin(-3.12), std::cos(3.10) + std::cos(-3.12));
  CHECK(std::abs(std::remainder(*offset - sound, 2 * M_PI)) < 0.02);
  CHECK(std::abs(phase.at<float>(30, 30)) < 0.05);
  CHECK(std::abs(phase.at<float>(30, 31)) < 0.05);
  CHECK(phase.at<float>(10, 10) == Approx(0.8).margin(0.05));
}
