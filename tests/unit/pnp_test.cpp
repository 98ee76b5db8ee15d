#include <catch2/catch.hpp>

#include <random>

#include "reconstruction/camera/pnp.hpp"
#include "tests/support/synthetic.hpp"

using namespace thermocell;

namespace {

struct Scene {
  Rigid3d cam_from_part;
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> normalized;
  std::vector<PnpCorrespondence> correspondences;
};

Scene make_scene(const CameraIntrinsics& camera, const Rigid3d& cam_from_part, std::vector<Eigen::Vector3d> points,
                 double noise_px, std::mt19937_64& rng) {
  Scene s{cam_from_part, std::move(points), {}, {}};
  std::normal_distribution<double> noise(0, noise_px);
  int id = 1;
  for (const auto& p : s.points) {
    const Eigen::Vector3d x = cam_from_part * p;
    s.normalized.push_back(x.head<2>() / x.z());
    const Eigen::Vector2d pixel = project(camera, x) + Eigen::Vector2d(noise(rng), noise(rng));
    s.correspondences.push_back({id++, p, pixel});
  }
  return s;
}

// Points uniform in a box in the camera frame, seen from a random rotation
// (the EPnP paper's protocol).
Scene box_scene(std::mt19937_64& rng, int n, bool planar) {
  const CameraIntrinsics camera = test::epnp_protocol_camera();
  std::uniform_real_distribution<double> xy(-2, 2), z(4, 8);
  const Eigen::Matrix3d r = test::random_rotation(rng);
  std::vector<Eigen::Vector3d> in_part;
  Eigen::Vector3d t;
  if (planar) {
    t = Eigen::Vector3d(0.3, -0.2, 6);
    for (int i = 0; i < n; ++i) in_part.emplace_back(xy(rng), xy(rng), 0);
    const Eigen::Matrix3d tilt = Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitX()).toRotationMatrix();
    return make_scene(camera, Rigid3d(tilt, t), in_part, 0, rng);
  }
  t = Eigen::Vector3d(0.1, 0.2, 0.3);
  const Rigid3d cam_from_part(r, t);
  for (int i = 0; i < n; ++i) in_part.push_back(cam_from_part.inverse() * Eigen::Vector3d(xy(rng), xy(rng), z(rng)));
  return make_scene(camera, cam_from_part, in_part, 0, rng);
}

double pose_error(const Rigid3d& a, const Rigid3d& b) {
  return rotation_angle_between(a, b) + (a.translation() - b.translation()).norm();
}

}  // namespace

TEST_CASE("Every solver recovers the exact pose from exact non-planar data", "[pnp]") {
  std::mt19937_64 rng(7);
  for (int trial = 0; trial < 20; ++trial) {
    const Scene s = box_scene(rng, 10, false);
    CHECK(pose_error(solve_dlt(s.points, s.normalized).cam_from_part, s.cam_from_part) < 1e-9);
    CHECK(pose_error(solve_epnp(s.points, s.normalized).cam_from_part, s.cam_from_part) < 1e-9);
    CHECK(pose_error(solve_lhm(s.points, s.normalized).cam_from_part, s.cam_from_part) < 1e-9);
  }
}

TEST_CASE("PPnP converges to the exact pose from a rough seed, and mostly from zero depths", "[pnp]") {
  std::mt19937_64 rng(8);
  int unseeded_exact = 0;
  const int trials = 20;
  for (int trial = 0; trial < trials; ++trial) {
    const Scene s = box_scene(rng, 10, false);
    const Rigid3d rough(Eigen::AngleAxisd(0.17, Eigen::Vector3d(1, 1, 0).normalized()) * s.cam_from_part.rotation(),
                        s.cam_from_part.translation() + Eigen::Vector3d(0.2, -0.1, 0.5));
    CHECK(pose_error(solve_ppnp(s.points, s.normalized, rough).cam_from_part, s.cam_from_part) < 1e-9);
    if (pose_error(solve_ppnp(s.points, s.normalized).cam_from_part, s.cam_from_part) < 1e-9) ++unseeded_exact;
  }
  // Zero initial depths (the authors' start) end in a wrong fixed point now and then.
  CHECK(unseeded_exact >= trials - 3);
}

TEST_CASE("Planar data: EPnP's planar variant, LHM and PPnP recover the pose, DLT refuses", "[pnp]") {
  std::mt19937_64 rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    const Scene s = box_scene(rng, 8, true);
    const PnpSolution epnp = solve_epnp(s.points, s.normalized);
    REQUIRE(epnp.ok);
    CHECK(pose_error(epnp.cam_from_part, s.cam_from_part) < 1e-9);
    CHECK(pose_error(solve_lhm(s.points, s.normalized, epnp.cam_from_part).cam_from_part, s.cam_from_part) < 1e-9);
    CHECK(pose_error(solve_ppnp(s.points, s.normalized, epnp.cam_from_part).cam_from_part, s.cam_from_part) < 1e-9);
    const PnpSolution dlt = solve_dlt(s.points, s.normalized);
    CHECK_FALSE(dlt.ok);
    CHECK_THAT(dlt.failure, Catch::StartsWith("DLT is ill-conditioned: the reference points are nearly coplanar"));
  }
}

namespace {

// Largest distance on the part between a surface point and where the estimated
// pose maps its true pixel (ray through the pixel intersected with the surface,
// here the points' own locations: the field is small enough to use the tangent plane).
double surface_error_mm(const CameraIntrinsics& camera, const Rigid3d& truth, const Rigid3d& estimate,
                        const std::vector<Eigen::Vector3d>& probes) {
  double worst = 0;
  const Rigid3d part_from_est = estimate.inverse();
  for (const auto& p : probes) {
    const Eigen::Vector3d x = truth * p;
    const Eigen::Vector2d pixel = project(camera, x);
    const Eigen::Vector2d ray = *undistort_pixel(camera, pixel);
    // Back-project onto the plane through p with the normal of the local surface (z in part).
    const Eigen::Vector3d origin = part_from_est.translation();
    const Eigen::Vector3d direction = part_from_est.rotation() * Eigen::Vector3d(ray.x(), ray.y(), 1);
    const Eigen::Vector3d normal = (p - Eigen::Vector3d(0, p.y(), -2000)).normalized();
    const double s = normal.dot(p - origin) / normal.dot(direction);
    worst = std::max(worst, (origin + s * direction - p).norm());
  }
  return worst;
}

}  // namespace

TEST_CASE("solve_pnp on exact thermography fields: every method, distortion included", "[pnp]") {
  std::mt19937_64 rng(3);
  const CameraIntrinsics camera = test::thesis_camera();
  for (double s_mm : {-400.0, 0.0, 250.0}) {
    const Rigid3d truth = test::field_camera(s_mm, 40, 2.0, rng);
    const Scene scene = make_scene(camera, truth, test::field_points(s_mm, 40), 0, rng);
    for (PnpMethod method : {PnpMethod::Auto, PnpMethod::Epnp, PnpMethod::Lhm, PnpMethod::Ppnp}) {
      PnpOptions options;
      options.method = method;
      const PnpResult r = solve_pnp(camera, scene.correspondences, options);
      INFO("method " << to_string(method) << " at s = " << s_mm);
      REQUIRE(r.ok);
      CHECK(pose_error(r.cam_from_part, truth) < 1e-9);
      CHECK(r.rms_px < 1e-6);
      CHECK(r.outliers.empty());
    }
    // The field's nine points are nearly coplanar (1.2 mm sagitta over 136 mm):
    // DLT refuses them, as in the seed thesis' fields 13-18.
    PnpOptions dlt;
    dlt.method = PnpMethod::Dlt;
    const PnpResult refused = solve_pnp(camera, scene.correspondences, dlt);
    CHECK_FALSE(refused.ok);
    CHECK_THAT(refused.failure, Catch::Contains("nearly coplanar"));
  }
}

TEST_CASE("solve_pnp with spot noise stays within its error estimate on the part", "[pnp]") {
  std::mt19937_64 rng(5);
  const CameraIntrinsics camera = test::thesis_camera();
  double sum_error = 0;
  double sum_estimate = 0;
  int within_three_sigma = 0;
  const int trials = 200;
  for (int trial = 0; trial < trials; ++trial) {
    const double s_mm = -400 + 800.0 * trial / trials;
    const Rigid3d truth = test::field_camera(s_mm, 0, 2.0, rng);
    const Scene scene = make_scene(camera, truth, test::field_points(s_mm, 0), 0.3, rng);
    PnpOptions options;
    options.pixel_sigma_px = 0.3;
    const PnpResult r = solve_pnp(camera, scene.correspondences, options);
    REQUIRE(r.ok);
    const double error = surface_error_mm(camera, truth, r.cam_from_part, test::field_points(s_mm, 0));
    sum_error += error;
    sum_estimate += r.est_error_mm;
    if (error <= 3 * r.est_error_mm) ++within_three_sigma;
  }
  // 0.3 px at 550 mm is 0.084 mm on the part; the largest of nine points' mapping
  // errors stays below twice that, and the estimate must be of the size of the truth.
  const double mean_error = sum_error / trials;
  CHECK(mean_error < 0.17);
  CHECK(mean_error > 0.2 * sum_estimate / trials);
  CHECK(mean_error < 3.0 * sum_estimate / trials);
  CHECK(within_three_sigma >= trials * 95 / 100);
}

TEST_CASE("One gross outlier among nine is found, reported and dropped", "[pnp]") {
  std::mt19937_64 rng(9);
  const CameraIntrinsics camera = test::thesis_camera();
  const Rigid3d truth = test::field_camera(100, -50, 2.0, rng);
  Scene scene = make_scene(camera, truth, test::field_points(100, -50), 0.2, rng);
  scene.correspondences[6].pixel += Eigen::Vector2d(14, -9);  // a reflection on the tool side
  const PnpResult r = solve_pnp(camera, scene.correspondences);
  REQUIRE(r.ok);
  REQUIRE(r.outliers.size() == 1);
  CHECK(r.outliers[0].id == 7);
  CHECK(r.outliers[0].residual_px > 10);
  CHECK(r.residuals_px[6] > 10);
  CHECK(r.rms_px < 0.5);
  CHECK(surface_error_mm(camera, truth, r.cam_from_part, test::field_points(100, -50)) < 0.2);

  PnpOptions keep;
  keep.reject_outlier = false;
  const PnpResult spoiled = solve_pnp(camera, scene.correspondences, keep);
  REQUIRE(spoiled.ok);
  CHECK(spoiled.outliers.empty());
  CHECK(spoiled.rms_px > 2);
}

TEST_CASE("solve_pnp refuses what cannot give a pose, with the reason", "[pnp]") {
  const CameraIntrinsics camera = test::thesis_camera();
  std::vector<PnpCorrespondence> three = {{1, {0, 0, 0}, {300, 200}}, {2, {10, 0, 0}, {330, 200}},
                                          {3, {0, 10, 0}, {300, 230}}};
  CHECK(solve_pnp(camera, three).failure == "need at least 4 correspondences, got 3");
  std::vector<PnpCorrespondence> line = three;
  line[1].point_in_part = {10, 0, 0};
  line[2].point_in_part = {20, 0, 0};
  line.push_back({4, {30, 0, 0}, {390, 200}});
  CHECK(solve_pnp(camera, line).failure == "the reference points are collinear: no pose follows from them");
  std::vector<PnpCorrespondence> twice = three;
  twice.push_back({3, {5, 5, 1}, {310, 210}});
  CHECK(solve_pnp(camera, twice).failure == "point id 3 appears twice");
  std::vector<PnpCorrespondence> nan = three;
  nan.push_back({4, {5, 5, std::nan("")}, {310, 210}});
  CHECK(solve_pnp(camera, nan).failure == "point 4 has a coordinate that is not a finite number");
}

TEST_CASE("The automatic choice ends in the lowest minimum any single solver's refined pose reaches", "[pnp]") {
  // solve_pnp's quick seeds stop at the first refined pose that passes the noise
  // check. That pose must be as good as what the full list of seeds would have kept:
  // here no solver, refined from its own closed form, ends in a lower reprojection
  // error. Noisy sets in general position, quasi-singular boxes and flat targets.
  const CameraIntrinsics camera = test::epnp_protocol_camera();
  std::mt19937_64 rng(2026);
  std::uniform_real_distribution<double> xy(-2, 2), z(4, 8), near_axis(1, 2);
  const auto cost = [&](const Rigid3d& pose, const std::vector<PnpCorrespondence>& c) {
    double sum = 0;
    for (const auto& p : c) sum += (project(camera, pose * p.point_in_part) - p.pixel).squaredNorm();
    return sum;
  };
  int worse = 0, compared = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const int kind = trial % 3;  // general, quasi-singular, planar
    const int n = 6 + trial % 5;
    const double sigma = 0.5 + (trial % 4) * 1.5;
    const Eigen::Matrix3d r = test::random_rotation(rng);
    std::vector<Eigen::Vector3d> in_cam;
    for (int i = 0; i < n; ++i) {
      if (kind == 1) {
        in_cam.emplace_back(near_axis(rng), near_axis(rng), z(rng));
      } else {
        in_cam.emplace_back(xy(rng), xy(rng), z(rng));
      }
    }
    Rigid3d cam_from_part(r, Eigen::Vector3d(0.1, -0.2, 0.3));
    std::vector<Eigen::Vector3d> in_part;
    for (const auto& p : in_cam) in_part.push_back(cam_from_part.inverse() * p);
    if (kind == 2) {
      cam_from_part = Rigid3d(Eigen::AngleAxisd(0.3 + 0.002 * trial, Eigen::Vector3d::UnitX()).toRotationMatrix(),
                              Eigen::Vector3d(0.3, -0.2, 6));
      for (auto& p : in_part) p.z() = 0;
    }
    const Scene s = make_scene(camera, cam_from_part, in_part, sigma, rng);
    PnpOptions options;
    options.pixel_sigma_px = sigma;
    options.reject_outlier = false;
    const PnpResult automatic = solve_pnp(camera, s.correspondences, options);
    REQUIRE(automatic.ok);
    const double automatic_cost = cost(automatic.cam_from_part, s.correspondences);
    for (const PnpMethod m : {PnpMethod::Dlt, PnpMethod::Epnp, PnpMethod::Lhm}) {
      options.method = m;
      const PnpResult single = solve_pnp(camera, s.correspondences, options);
      if (!single.ok) continue;
      ++compared;
      if (cost(single.cam_from_part, s.correspondences) < automatic_cost * (1 - 1e-6)) {
        if (worse++ < 3) {
          UNSCOPED_INFO("trial " << trial << " (kind " << kind << ", n " << n << ", sigma " << sigma << "): "
                                 << to_string(m) << " reaches " << cost(single.cam_from_part, s.correspondences)
                                 << " px^2, the automatic choice " << automatic_cost);
        }
      }
    }
  }
  CHECK(compared > 600);
  CHECK(worse == 0);
}
