// The dry run's defect matching against the scene's planted defects, on hand-made
// cases whose right answer is plain.
#include <catch2/catch.hpp>

#include "sim/truth/defect_match.hpp"

using namespace thermocell;

namespace {

config::PlantedDefect planted(const char* id, Eigen::Vector3d centre, double size_mm, double depth_mm) {
  config::PlantedDefect p;
  p.id = id;
  p.center_in_part = centre;
  p.size_mm = size_mm;
  p.depth_mm = depth_mm;
  return p;
}

std::vector<Eigen::Vector3d> centres(const std::vector<config::PlantedDefect>& scene) {
  std::vector<Eigen::Vector3d> out;
  for (const auto& p : scene) out.push_back(p.center_in_part);
  return out;
}

}  // namespace

TEST_CASE("Defect match: nearest within reach, fragments, false positives, missed and too deep", "[truth]") {
  const std::vector<config::PlantedDefect> scene = {
      planted("A", {0, 0, 0}, 10, 0.5),     // found twice
      planted("B", {100, 0, 0}, 10, 0.5),   // missed
      planted("C", {200, 0, 0}, 10, 3.0),   // where the claim says nothing shows, found anyway
  };
  const std::vector<sim::FoundDefect> found = {
      {1, {3, 0, 0}},       // A, 3 mm off: a fragment
      {2, {1, 0, 0}},       // A, 1 mm off: the match
      {3, {50, 0, 0}},      // nothing within 5 + 5 mm
      {4, {200, 9.9, 0}},   // C at 9.9 mm: within radius 5 + margin 5
  };
  const sim::DefectGrade g = sim::match_defects(found, scene, centres(scene), {true, true, false});
  REQUIRE(g.matches.size() == 3);
  CHECK(g.matches[0].found == 1);
  CHECK(g.matches[0].planted == 0);
  CHECK(g.matches[0].fragment);
  CHECK(g.matches[1].found == 2);
  CHECK_FALSE(g.matches[1].fragment);
  CHECK(g.matches[1].error_mm == Approx(1.0));
  CHECK(g.matches[2].planted == 2);
  REQUIRE(g.false_positives.size() == 1);
  CHECK(g.false_positives[0].id == 3);
  CHECK(g.missed == std::vector<std::size_t>{1});
  CHECK(g.beyond == std::vector<std::size_t>{2});
  CHECK(g.expected == 2);
  CHECK(g.found == 1);
  REQUIRE(g.localisation_mm.size() == 2);  // A's best and C's
  CHECK(g.localisation_mm[0] == Approx(1.0));
  CHECK(g.localisation_mm[1] == Approx(9.9));
}

TEST_CASE("Defect match: a found defect between two planted ones goes to the nearer", "[truth]") {
  const std::vector<config::PlantedDefect> scene = {planted("A", {0, 0, 0}, 20, 0.5), planted("B", {12, 0, 0}, 20, 0.5)};
  const sim::DefectGrade g = sim::match_defects({{7, {8, 0, 0}}}, scene, centres(scene), {true, true});
  REQUIRE(g.matches.size() == 1);
  CHECK(g.matches[0].planted == 1);
  CHECK(g.found == 1);
  CHECK(g.missed == std::vector<std::size_t>{0});
}

TEST_CASE("Defect match: truth at the given centres, a claim per planted defect", "[truth]") {
  const std::vector<config::PlantedDefect> scene = {planted("A", {0, 0, 50}, 10, 1.0), planted("B", {100, 0, 0}, 10, 1.0)};
  // A's truth lies 50 mm below its scene centre; the claim leaves B out.
  const sim::DefectGrade g = sim::match_defects({{1, {0.5, 0, 0}}}, scene, {{0, 0, 0}, {100, 0, 0}}, {true, false});
  REQUIRE(g.matches.size() == 1);
  CHECK(g.matches[0].error_mm == Approx(0.5));
  CHECK(g.expected == 1);
  CHECK(g.beyond == std::vector<std::size_t>{1});
  CHECK_THROWS(sim::match_defects({}, scene, {{0, 0, 0}}, {true, true}));
}
