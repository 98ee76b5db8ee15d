// A verification's verdict (controller/verification.hpp) on hand-made reports of a
// certified block whose right answers are plain: every insert found in place at
// its depth passes; an insert 6 mm off, one missing, one at the wrong depth, a
// false call and an expired certificate each fail, named.
#include "controller/verification.hpp"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

using namespace thermocell;
using nlohmann::json;

namespace {

config::StandardCertificate block() {
  config::StandardCertificate c;
  c.id = "TS-0001";
  c.date = "2026-12-01";
  c.expiry = "2027-11-30";
  c.material.thickness_mm = 4;
  for (const auto& [id, x, depth] :
       {std::tuple{"S1", -60.0, 0.5}, std::tuple{"S2", 0.0, 1.0}, std::tuple{"S3", 60.0, 1.5}}) {
    config::PlantedDefect d;
    d.id = id;
    d.size_mm = 10;
    d.center_in_part = Eigen::Vector3d(x, 0, 0);
    d.depth_mm = depth;
    c.inserts.push_back(d);
  }
  c.tolerances = {2, 0.3, 25};
  return c;
}

json defect(int id, double x, double y, double depth) {
  return {{"id", id}, {"centroid_mm", {x, y, 0}}, {"depth_estimate", {{"depth_mm", depth}}}};
}

}  // namespace

TEST_CASE("Verification: every certified insert found in place at its depth passes", "[verification]") {
  const json report = {
      {"defects", {defect(1, -59.6, 0.4, 0.55), defect(2, 0.8, -0.5, 0.8), defect(3, 60.2, 1.1, 1.8)}}};
  const auto v = controller::verify(block(), report, "2026-12-25");
  INFO(to_json(v).dump(1));
  CHECK(v.pass);
  CHECK(v.problems.empty());
  REQUIRE(v.inserts.size() == 3);
  CHECK(v.inserts[2].defect == 3);
  CHECK(v.inserts[2].position_error_mm == Approx(std::hypot(0.2, 1.1)));
  CHECK(to_json(v)["verdict"] == "pass");
}

TEST_CASE("Verification: an insert 6 mm off, one missing, a wrong depth and a false call fail, each named",
          "[verification]") {
  const json off = {{"defects", {defect(1, -54, 0, 0.5), defect(2, 0, 0, 1.0), defect(3, 60, 0, 1.5)}}};
  const auto moved = controller::verify(block(), off, "2026-12-25");
  CHECK_FALSE(moved.pass);
  REQUIRE(moved.problems.size() == 1);
  CHECK_THAT(moved.problems[0], Catch::Contains("insert S1") && Catch::Contains("6.00 mm from its certified centre"));

  const json missing = {{"defects", {defect(2, 0, 0, 1.0), defect(3, 60, 0, 2.1), defect(7, 150, 40, 0.4)}}};
  const auto v = controller::verify(block(), missing, "2026-12-25");
  INFO(to_json(v).dump(1));
  CHECK_FALSE(v.pass);
  CHECK_FALSE(v.inserts[0].found);
  CHECK_THAT(v.inserts[0].problem, Catch::Contains("not found"));
  CHECK_THAT(v.inserts[2].problem, Catch::Contains("depth 2.10 mm where the certificate has 1.5 mm"));
  CHECK(v.false_calls == std::vector<int>{7});
  CHECK(v.problems.size() == 3);
}

TEST_CASE("Verification: a certificate out of its dates fails whatever the job found", "[verification]") {
  const json report = {{"defects", {defect(1, -60, 0, 0.5), defect(2, 0, 0, 1.0), defect(3, 60, 0, 1.5)}}};
  CHECK(controller::verify(block(), report, "2027-11-30").pass);
  const auto late = controller::verify(block(), report, "2027-12-01");
  CHECK_FALSE(late.pass);
  CHECK_THAT(late.problems.at(0), Catch::Contains("TS-0001 expired on 2027-11-30"));
  CHECK_FALSE(controller::verify(block(), report, "2026-11-30").pass);
  CHECK_THROWS_WITH(
      controller::verify(block(), json{{"defects", {{{"id", 1}, {"centroid_mm", "here"}}}}}, "2026-12-25"),
      Catch::Contains("defects[0].centroid_mm"));
}
