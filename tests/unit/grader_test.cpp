// The dry-run grader and the scene geometry it shares with the renderer, on
// hand-made scenes and reports whose right answers are plain.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
#include <numbers>

#include "config/part_mesh.hpp"
#include "sim/scene/scene_geometry.hpp"
#include "sim/truth/grader.hpp"

using namespace thermocell;
using nlohmann::json;

namespace {

config::PlantedDefect planted(const char* id, Eigen::Vector3d centre, double depth_mm,
                              config::PlantedDefect::Kind kind = config::PlantedDefect::Kind::AirGap) {
  config::PlantedDefect p;
  p.id = id;
  p.center_in_part = centre;
  p.size_mm = 10;
  p.depth_mm = depth_mm;
  p.kind = kind;
  return p;
}

// A dome of 500 mm radius: its surface at (x, y) is z = sqrt(R^2 - x^2 - y^2) - R.
config::SceneConfig dome_scene() {
  config::SceneConfig s;
  s.name = "dome";
  s.part.kind = config::PartConfig::Kind::DomeSector;
  s.part.radius_mm = 500;
  s.part.length_mm = 400;
  s.part.vertex_spacing_mm = 2;
  return s;
}

double dome_z(double x, double y) { return std::sqrt(500.0 * 500 - x * x - y * y) - 500; }

json report_with(const json& defects, const json& depths = {{"air_gap", 2.0}, {"ptfe_film", 1.0}, {"release_film", 1.0},
                                                           {"aluminium_foil", 1.0}}) {
  return {{"claims", {{"detectable_depth_mm", depths}}}, {"defects", defects}, {"fields", json::array()}};
}

json found(int id, const Eigen::Vector3d& p, double depth = -1) {
  json d = {{"id", id}, {"centroid_mm", {p.x(), p.y(), p.z()}}};
  if (depth >= 0) d["depth_estimate"] = {{"depth_mm", depth}, {"uncertainty_mm", 0.1}, {"constrained", true}};
  return d;
}

}  // namespace

TEST_CASE("Grader: a centre given off the surface is graded at the surface point the renderer uses", "[truth]") {
  config::SceneConfig scene = dome_scene();
  // 20 mm above the dome at (100, 50) along z: the nearest surface point lies along
  // the dome's radius, not straight below.
  const Eigen::Vector3d off(100, 50, dome_z(100, 50) + 20);
  scene.defects = {planted("A", off, 0.5)};
  const Eigen::Vector3d centre(0, 0, -500);
  const Eigen::Vector3d on_surface = centre + (off - centre).normalized() * 500;

  const Mesh mesh = config::build_part_mesh(scene.part);
  const auto placed = sim::place_defects(scene, mesh);
  REQUIRE(placed.size() == 1);
  CHECK((placed[0].nominal - on_surface).norm() < 0.05);
  CHECK((placed[0].real - placed[0].nominal).norm() < 1e-12);  // no deviation in this scene

  const json grade = sim::grade_report(scene, report_with(json::array({found(1, on_surface + Eigen::Vector3d(0.3, 0, 0))})));
  INFO(grade.dump(1));
  CHECK(grade["planted_found"] == 1);
  CHECK(grade["false_positives"].empty());
  CHECK(grade["localisation_error_mm"]["max"].get<double>() == Approx(0.3).margin(0.06));
  CHECK(grade["planted_centres_mm"]["A"][2].get<double>() == Approx(on_surface.z()).margin(0.05));
}

TEST_CASE("Grader: each planted defect is expected to the depth the report claims for its kind", "[truth]") {
  config::SceneConfig scene = dome_scene();
  using K = config::PlantedDefect::Kind;
  scene.defects = {planted("AIR", {0, 0, 0}, 1.5, K::AirGap), planted("PTFE", {100, 0, dome_z(100, 0)}, 1.5, K::PtfeFilm),
                   planted("DEEP", {-100, 0, dome_z(-100, 0)}, 2.5, K::AirGap)};
  // Nothing found: the air gap at 1.5 mm is missed; the PTFE film at 1.5 mm and the
  // air gap at 2.5 mm lie beyond what the report claims for their kinds.
  const json grade = sim::grade_report(scene, report_with(json::array()));
  INFO(grade.dump(1));
  CHECK(grade["planted_expected"] == 1);
  CHECK(grade["planted_found"] == 0);
  REQUIRE(grade["missed"].size() == 1);
  CHECK(grade["missed"][0]["planted"] == "AIR");
  REQUIRE(grade["beyond_detectable_depth"].size() == 2);
  CHECK(grade["beyond_detectable_depth"][0]["planted"] == "PTFE");
  CHECK(grade["beyond_detectable_depth"][0]["detectable_depth_mm"] == 1.0);
  CHECK(grade["beyond_detectable_depth"][1]["planted"] == "DEEP");

  // Found where it is, with a depth estimate: graded against the bound of 25 % or
  // 0.3 mm, whichever is larger.
  const json good = sim::grade_report(scene, report_with(json::array({found(4, {0, 0, 0}, 1.8)})));
  CHECK(good["planted_found"] == 1);
  CHECK(good["depth_graded"] == 1);
  CHECK(good["depth_within_bound"] == 1);
  CHECK(good["matches"][0]["depth_error_mm"].get<double>() == Approx(0.3));
  const json bad = sim::grade_report(scene, report_with(json::array({found(4, {0, 0, 0}, 2.0)})));
  CHECK(bad["depth_within_bound"] == 0);
  CHECK(bad["matches"][0]["depth_within_bound"] == false);
  // A depth the report itself calls unconstrained is not graded.
  json loose = found(4, {0, 0, 0}, 2.0);
  loose["depth_estimate"]["constrained"] = false;
  CHECK(sim::grade_report(scene, report_with(json::array({loose})))["depth_graded"] == 0);
  // Strong at three frequencies but narrower than the depth model's domain: graded,
  // and counted apart from the depths inside the domain.
  json narrow = found(4, {0, 0, 0}, 2.0);
  narrow["depth_estimate"]["constrained"] = false;
  narrow["depth_estimate"]["wide_enough"] = false;
  narrow["depth_estimate"]["frequencies_above_5_sigma"] = 3;
  const json narrow_grade = sim::grade_report(scene, report_with(json::array({narrow})));
  CHECK(narrow_grade["depth_graded"] == 1);
  CHECK(narrow_grade["depth_within_bound"] == 0);
  CHECK(narrow_grade["matches"][0]["depth_in_model_domain"] == false);
  CHECK(narrow_grade["depth_in_model_domain"]["graded"] == 0);
  CHECK(good["depth_in_model_domain"]["graded"] == 1);
  CHECK(good["depth_in_model_domain"]["within_bound"] == 1);
  // Weak at all but one: not graded, whatever it claims.
  json weak = found(4, {0, 0, 0}, 2.0);
  weak["depth_estimate"]["frequencies_above_5_sigma"] = 1;
  CHECK(sim::grade_report(scene, report_with(json::array({weak})))["depth_graded"] == 0);
}

TEST_CASE("Grader: a planted defect in a band of depths the claim leaves blind is not expected", "[truth]") {
  config::SceneConfig scene = dome_scene();
  using K = config::PlantedDefect::Kind;
  // A release film shows from the surface to 0.45 mm and from 0.55 to 1.9 mm, as at
  // the demo plan's frequencies: at 0.5 mm it is beyond the claim, at 0.7 mm expected.
  scene.defects = {planted("BLIND", {0, 0, 0}, 0.5, K::ReleaseFilm), planted("SHOWN", {100, 0, dome_z(100, 0)}, 0.7, K::ReleaseFilm)};
  json report = report_with(json::array());
  report["claims"]["detectable_depth_mm"]["release_film"] = 1.9;
  report["claims"]["detectable_depth_ranges_mm"] = {{"air_gap", {{0, 2.0}}},
                                                   {"ptfe_film", {{0, 1.0}}},
                                                   {"release_film", {{0, 0.45}, {0.55, 1.9}}},
                                                   {"aluminium_foil", json::array()}};
  const json grade = sim::grade_report(scene, report);
  INFO(grade.dump(1));
  CHECK(grade["planted_expected"] == 1);
  REQUIRE(grade["missed"].size() == 1);
  CHECK(grade["missed"][0]["planted"] == "SHOWN");
  REQUIRE(grade["beyond_detectable_depth"].size() == 1);
  CHECK(grade["beyond_detectable_depth"][0]["planted"] == "BLIND");
  CHECK(grade["beyond_detectable_depth"][0]["shows_at_mm"][1][0] == 0.55);
  // Without the ranges, the deepest depth alone expects both.
  report["claims"].erase("detectable_depth_ranges_mm");
  CHECK(sim::grade_report(scene, report)["planted_expected"] == 2);
  // A malformed range is refused by name.
  report["claims"]["detectable_depth_ranges_mm"] = {{"air_gap", json::array()}, {"ptfe_film", json::array()},
                                                   {"release_film", {{0.55}}}, {"aluminium_foil", json::array()}};
  CHECK_THROWS_WITH(sim::grade_report(scene, report), Catch::Contains("detectable_depth_ranges_mm.release_film"));
}

TEST_CASE("Grader: a report without its claims or with a malformed defect is refused by name", "[truth]") {
  config::SceneConfig scene = dome_scene();
  scene.defects = {planted("A", {0, 0, 0}, 0.5)};
  json no_claims = report_with(json::array());
  no_claims.erase("claims");
  CHECK_THROWS_WITH(sim::grade_report(scene, no_claims), Catch::Contains("'claims'"));
  json no_kind = report_with(json::array(), {{"ptfe_film", 1.0}});
  CHECK_THROWS_WITH(sim::grade_report(scene, no_kind), Catch::Contains("'air_gap'"));
  CHECK_THROWS_WITH(sim::grade_report(scene, report_with(json::array({{{"id", 1}, {"centroid_mm", {1, 2}}}}))),
                    Catch::Contains("defects[0].centroid_mm"));
  CHECK_THROWS_WITH(sim::grade_report(scene, report_with(json::array({{{"centroid_mm", {1, 2, 3}}}}))),
                    Catch::Contains("defects[0] has no 'id'"));
}

TEST_CASE("Scene geometry: the real part deviates smoothly by at most its amplitude, the same for a seed", "[truth]") {
  const config::PartDeviation deviation{0.5, 300};
  const sim::SurfaceDeviation a(deviation, 11), b(deviation, 11), c(deviation, 12);
  double peak = 0, steepest = 0, differs = 0;
  for (double x = -500; x <= 500; x += 5) {
    for (double y = -250; y <= 250; y += 5) {
      const Eigen::Vector3d p(x, y, 0);
      peak = std::max(peak, std::abs(a.at(p)));
      steepest = std::max(steepest, std::abs(a.at(p + Eigen::Vector3d(1, 0, 0)) - a.at(p)));
      differs = std::max(differs, std::abs(a.at(p) - c.at(p)));
      REQUIRE(a.at(p) == b.at(p));
    }
  }
  CHECK(peak <= 0.5);
  CHECK(peak > 0.2);  // four waves rarely cancel everywhere
  // The slope of a wave of wavelength 300 mm and amplitude 0.5 mm: 2 pi 0.5 / 300 per mm.
  CHECK(steepest <= 2 * std::numbers::pi * 0.5 / 300 + 1e-9);
  CHECK(differs > 0.05);
  CHECK(sim::SurfaceDeviation({0, 300}, 11).none());
}

TEST_CASE("Scene geometry: the projector's true pose is off by its alignment residual, the jitter by its sigma", "[truth]") {
  config::SceneConfig scene;
  scene.seed = 3;
  scene.part = {config::PartConfig::Kind::FlatPlate, {}, 0, 600, 400, 4, {}};
  scene.projector.alignment_residual_mm = 0.3;
  scene.projector.pose_error = true;
  const Mesh mesh = config::build_part_mesh(scene.part);
  const sim::ProjectorModel model(scene, mesh);
  const sim::SurfaceDeviation flat({0, 300}, 3);
  double square = 0;
  for (const auto& v : mesh.vertices) {
    const Eigen::Vector3d p = v.cast<double>();
    const auto hit = sim::hit_real_surface(model.beam_to(p), p, Eigen::Vector3d::UnitZ(), flat);
    CHECK(std::abs(hit.point.z()) < 1e-6);  // on the plate
    square += (hit.point - p).squaredNorm();
  }
  const double rms = std::sqrt(square / static_cast<double>(mesh.vertices.size()));
  // The residual is the RMS of the rigid error over the part; the beam meets the
  // plate a little away from the moved point (the error's part along the beam).
  CHECK(rms == Approx(0.3).epsilon(0.5));
  CHECK(rms > 0.05);

  scene.projector.pose_error = false;
  scene.projector.pointing_jitter_mm = 0.1;
  const sim::ProjectorModel jittery(scene, mesh);
  double jitter_square = 0;
  int n = 0;
  for (double x = -250; x <= 250; x += 10) {
    for (double y = -150; y <= 150; y += 10, ++n) {
      const Eigen::Vector3d p(x, y, 0);
      const auto hit = sim::hit_real_surface(jittery.beam_to(p), p, Eigen::Vector3d::UnitZ(), flat);
      REQUIRE((sim::hit_real_surface(jittery.beam_to(p), p, Eigen::Vector3d::UnitZ(), flat).point - hit.point).norm() == 0);
      jitter_square += (hit.point - p).squaredNorm();
    }
  }
  // Two axes of sigma 0.1 mm across a beam nearly square to the plate.
  CHECK(std::sqrt(jitter_square / n) == Approx(0.1 * std::sqrt(2.0)).epsilon(0.15));

  // A beam onto a surface raised by 1 mm meets it 1 mm up, shifted along the beam.
  const sim::ProjectorModel::Beam slanted{{0, -3000, 3000}, Eigen::Vector3d(0, 1, -1).normalized()};
  const sim::SurfaceDeviation raised({1, 1e9}, 3);  // one wave of 1e9 mm: constant over the plate
  const double up = raised.at({0, 0, 0});
  const auto hit = sim::hit_real_surface(slanted, {0, 0, 0}, Eigen::Vector3d::UnitZ(), raised);
  CHECK(hit.point.z() == Approx(up).margin(1e-9));
  CHECK(hit.point.y() == Approx(-up).margin(1e-9));
  CHECK(hit.cos_incidence == Approx(std::sqrt(0.5)));
}

TEST_CASE("Grader: the accuracy budget counts the fields whose true error stayed within the 95 % prediction", "[truth]") {
  config::SceneConfig scene = dome_scene();
  json report = report_with(json::array());
  report["fields"] = json::array({
      {{"field", 1}, {"predicted_error_95_mm", 0.4}, {"pose_error_mm", {{"mean_mm", 0.2}, {"max_mm", 0.3}}}},
      {{"field", 2}, {"predicted_error_95_mm", 0.4}, {"pose_error_mm", {{"mean_mm", 0.3}, {"max_mm", 0.5}}}},
      {{"field", 3}, {"pose_error_mm", {{"mean_mm", 2.0}, {"max_mm", 2.5}}}},  // robot pose: no prediction
  });
  const json grade = sim::grade_report(scene, report);
  CHECK(grade["accuracy_budget"]["fields"] == 2);
  CHECK(grade["accuracy_budget"]["within_95_prediction"] == 1);
  CHECK(grade["accuracy_budget"]["fraction"].get<double>() == Approx(0.5));
  CHECK(grade["pose_error_mm"]["n"] == 3);
  CHECK(grade["pose_error_mm"]["max"].get<double>() == Approx(2.0));
}

TEST_CASE("Grader: the robot's pose is graded against the largest error of the scene's robot model", "[truth]") {
  config::SceneConfig scene = dome_scene();
  scene.robot_error.position_error_max_mm = 2.0;
  scene.robot_error.warm_up_drift_mm = 1.0;
  scene.robot_error.thermal_drift_mm_per_h = 0.5;
  scene.robot_error.orientation_error_deg = 0.0;
  CHECK(sim::robot_error_bound_mm(scene.robot_error) == Approx(3.5));
  scene.robot_error.orientation_error_deg = 0.1;
  // 0.1 degree over the 1 m lever: 1.745 mm more.
  const double bound = sim::robot_error_bound_mm(scene.robot_error);
  CHECK(bound == Approx(3.5 + 1000 * std::tan(0.1 * std::numbers::pi / 180)));
  json report = report_with(json::array());
  report["fields"] = json::array({
      {{"field", 1}, {"pose_method", "robot"}, {"pose_error_mm", {{"mean_mm", 2.0}, {"max_mm", 3.0}}},
       {"robot_pose_error_mm", {{"mean_mm", 2.0}, {"max_mm", 3.0}}}},
      {{"field", 2}, {"pose_method", "robot"}, {"pose_error_mm", {{"mean_mm", 5.0}, {"max_mm", 6.0}}},
       {"robot_pose_error_mm", {{"mean_mm", 5.0}, {"max_mm", 6.0}}}},
      {{"field", 3}, {"pose_method", "pnp"}, {"pose_error_mm", {{"mean_mm", 0.1}, {"max_mm", 0.2}}},
       {"robot_pose_error_mm", {{"mean_mm", 1.0}, {"max_mm", 1.5}}}},
  });
  const json grade = sim::grade_report(scene, report);
  const json& robot = grade["robot_error"];
  CHECK(robot["bound_mm"].get<double>() == Approx(bound));
  CHECK(robot["robot_method_fields"] == 2);
  CHECK(robot["robot_method_within_bound"] == 1);
  CHECK(robot["robot_pose_fields"] == 3);
  CHECK(robot["robot_pose_within_bound"] == 2);
  CHECK_THAT(sim::grade_json_lines(grade), Catch::Contains("graded_robot_method_fields_within_bound"));
}

TEST_CASE("Grader: with a POD study a planted defect is expected when it is at least its band's a90/95 across",
          "[truth][pod]") {
  config::SceneConfig scene = dome_scene();
  // Every one within the 1D prediction's depth: the study decides alone.
  scene.defects = {
      planted("wide", Eigen::Vector3d(0, 0, 0), 0.7), planted("narrow", Eigen::Vector3d(100, 0, dome_z(100, 0)), 0.7),
      planted("no-bound", Eigen::Vector3d(-100, 0, dome_z(-100, 0)), 1.2),
      planted("no-band", Eigen::Vector3d(0, 100, dome_z(0, 100)), 0.8, config::PlantedDefect::Kind::PtfeFilm)};
  scene.defects[0].size_mm = 12;
  scene.defects[1].size_mm = 4;
  scene.defects[2].size_mm = 20;
  json report = report_with(json::array());
  report["capability"] = {{"source", "pod_study"},
                          {"bands",
                           {{{"kind", "air_gap"}, {"depth_mm", {0.5, 1.0}}, {"a90_95_mm", 6.0}},
                            {{"kind", "air_gap"}, {"depth_mm", {1.0, 1.5}}, {"a90_95_mm", nullptr}}}}};
  const json grade = sim::grade_report(scene, report);
  INFO(grade.dump(1));
  CHECK(grade["expected_by"] == "pod_study");
  CHECK(grade["planted_expected"] == 1);
  REQUIRE(grade["missed"].size() == 1);
  CHECK(grade["missed"][0]["planted"] == "wide");
  REQUIRE(grade["beyond_detectable_depth"].size() == 3);
  CHECK(grade["beyond_detectable_depth"][0]["planted"] == "narrow");
  CHECK(grade["beyond_detectable_depth"][0]["a90_95_mm"] == 6.0);
  CHECK(grade["beyond_detectable_depth"][1]["a90_95_mm"].is_null());
  CHECK(grade["beyond_detectable_depth"][2]["a90_95_mm"].is_null());

  // Without a study, the model's prediction: all four within its depths.
  report["capability"] = {{"source", "none"}};
  const json by_model = sim::grade_report(scene, report);
  CHECK(by_model["expected_by"] == "model_prediction");
  CHECK(by_model["planted_expected"] == 4);

  report["capability"] = {{"source", "pod_study"}, {"bands", {{{"kind", "air_gap"}, {"depth_mm", "deep"}}}}};
  CHECK_THROWS_WITH(sim::grade_report(scene, report), Catch::Contains("capability.bands[0].depth_mm"));
}
