#include <catch2/catch.hpp>

#include <random>

#include "reconstruction/geometry/frames.hpp"
#include "reconstruction/geometry/geometry.hpp"
#include "reconstruction/camera/handeye.hpp"
#include "tests/support/hand_eye_stations.hpp"

using namespace thermocell;


TEST_CASE("Tsai-Lenz recovers the thesis flange_from_cam from exact stations", "[handeye]") {
  std::mt19937_64 rng(1);
  const Rigid3d truth = from_kuka({17.711, 38.240, 705.076, 150.584, -0.236, -35.485});
  const Rigid3d base_from_target = from_kuka({1500, -200, 100, 10, 0, 0});
  const auto data = test::hand_eye_stations(truth, base_from_target, 12, 0, 0, rng);
  const HandEyeResult r = calibrate_hand_eye(data, HandEyeMethod::TsaiLenz);
  REQUIRE(r.ok);
  CHECK((r.flange_from_cam.translation() - truth.translation()).norm() < 1e-6);
  CHECK(rotation_angle_between(r.flange_from_cam, truth) < 1e-9);
  CHECK(r.rms_translation_mm < 1e-6);
  CHECK((r.base_from_target.translation() - base_from_target.translation()).norm() < 1e-6);
}

TEST_CASE("Hand-eye with noisy target poses: ours and OpenCV's land near the truth", "[handeye]") {
  std::mt19937_64 rng(2);
  const Rigid3d truth = from_kuka({17.711, 38.240, 705.076, 150.584, -0.236, -35.485});
  const Rigid3d base_from_target = from_kuka({1500, -200, 100, 10, 0, 0});
  // 0.2 mm and 0.02 deg on each target pose: what PnP on a dot grid gives at 550 mm.
  const auto data = test::hand_eye_stations(truth, base_from_target, 20, 0.2, 0.02, rng);
  for (HandEyeMethod m : {HandEyeMethod::TsaiLenz, HandEyeMethod::OpenCvTsai, HandEyeMethod::OpenCvPark,
                          HandEyeMethod::OpenCvHoraud, HandEyeMethod::OpenCvDaniilidis}) {
    const HandEyeResult r = calibrate_hand_eye(data, m);
    INFO(to_string(m));
    REQUIRE(r.ok);
    CHECK((r.flange_from_cam.translation() - truth.translation()).norm() < 1.5);
    CHECK(rotation_angle_between(r.flange_from_cam, truth) * 180 / M_PI < 0.1);
    CHECK(r.rms_translation_mm < 2.0);
  }
  // A wrong hand-eye shows in the residuals.
  const Rigid3d off = truth * from_kuka({5, 0, 0, 0.5, 0, 0});
  CHECK(hand_eye_residuals(data, off).rms_translation_mm > 3 * calibrate_hand_eye(data, HandEyeMethod::TsaiLenz).rms_translation_mm);
}

TEST_CASE("Hand-eye refuses too few or degenerate stations", "[handeye]") {
  std::mt19937_64 rng(3);
  const Rigid3d truth = from_kuka({17.7, 38.2, 705, 150, 0, -35});
  const auto data = test::hand_eye_stations(truth, Rigid3d(), 2, 0, 0, rng);
  CHECK(calibrate_hand_eye(data, HandEyeMethod::TsaiLenz).failure == "hand-eye needs at least 3 stations, got 2");
  // Pure translations: no rotation between stations.
  std::vector<HandEyeStation> shifted;
  for (int i = 0; i < 5; ++i) {
    const Rigid3d base_from_flange(Eigen::Matrix3d::Identity(), Eigen::Vector3d(100.0 * i, 0, 0));
    shifted.push_back({base_from_flange, (base_from_flange * truth).inverse()});
  }
  CHECK_THAT(calibrate_hand_eye(shifted, HandEyeMethod::TsaiLenz).failure, Catch::Contains("rotate by 2 deg"));
}
