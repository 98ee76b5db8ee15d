// The model-assisted POD study (sim/pod/pod_study.hpp) on a plate the shipped plans
// do not contain, with the demo cell's error sources: wide shallow inserts are
// found and stand far above the detector's threshold, narrow deep ones are not and
// do not, the sound laminate gives no false call, the same seed gives the same
// study, and pod.csv reads back as written.
#include "sim/pod/pod_study.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <set>

#include "config/load.hpp"
#include "tests/support/plate_scene.hpp"
#include "tests/support/temp_dir.hpp"

using namespace thermocell;

namespace {

// A 400 x 220 mm plate, two fields side by side, the demo plan's lock-in steps.
config::PlanConfig two_field_plate() {
  const config::PlanConfig demo = config::load_plan(test::source_dir() / "config/plans/demo.yaml");
  config::PlanConfig plan = test::plate_plan(
      {{-80, 0, 0}, {80, 0, 0}}, {{-60, -50, 0}, {0, -50, 0}, {60, -50, 0}, {-60, 50, 0}, {0, 50, 0}, {60, 50, 0}},
      demo.lockin.front());
  plan.lockin = demo.lockin;
  plan.excitation = demo.excitation;
  plan.thickness_mm = 4;
  plan.in_plane_anisotropy = demo.in_plane_anisotropy;
  plan.part.kind = config::PartConfig::Kind::FlatPlate;
  plan.part.length_mm = 400;
  plan.part.width_mm = 220;
  plan.part.vertex_spacing_mm = 2;
  return plan;
}

bool strong_kind(config::PlantedDefect::Kind k) {
  return k == config::PlantedDefect::Kind::AirGap || k == config::PlantedDefect::Kind::PtfeFilm;
}

}  // namespace

TEST_CASE("POD study: wide shallow inserts are hits above threshold, narrow deep ones are not, no false call",
          "[pod]") {
  const config::CellConfig cell = config::load_cell(test::source_dir() / "config/cells/demo.yaml");
  const config::PlanConfig plan = two_field_plate();
  sim::PodStudySettings wide;
  wide.inserts_per_kind = 2;
  wide.seed = 3;
  wide.min_diameter_mm = 16;
  wide.max_diameter_mm = 20;
  wide.min_depth_mm = 0.3;
  wide.max_depth_mm = 0.6;
  std::size_t reported = 0;
  wide.progress = [&](std::size_t done, std::size_t total) {
    CHECK(total == 8);
    reported = done;
  };
  const sim::PodStudy shallow = sim::run_pod_study(cell, plan, wide);
  REQUIRE(shallow.inserts.size() == 8);
  CHECK(reported == 8);
  CHECK(shallow.false_calls == 0);
  CHECK(shallow.sound_area_m2 > 0.02);
  std::set<std::string> ids;
  for (std::size_t i = 0; i < shallow.inserts.size(); ++i) {
    const sim::PodInsert& insert = shallow.inserts[i];
    INFO(config::to_string(insert.defect.kind) << " " << insert.defect.size_mm << " mm at " << insert.defect.depth_mm
                                               << " mm: a-hat " << insert.a_hat << ", hit " << insert.hit);
    ids.insert(insert.defect.id);
    CHECK(insert.defect.depth_mm >= 0.3);
    CHECK(insert.defect.depth_mm <= 0.6);
    CHECK(std::abs(insert.defect.center_in_part.z()) < 1e-6);  // on the plate
    for (std::size_t j = 0; j < i; ++j) {
      if (shallow.inserts[j].panel == insert.panel) {
        CHECK((shallow.inserts[j].defect.center_in_part - insert.defect.center_in_part).norm() >=
              sim::kInsertPitchMm - 1e-6);
      }
    }
    if (strong_kind(insert.defect.kind)) {
      CHECK(insert.hit);
      CHECK(insert.a_hat > shallow.limits.decision);
    }
  }
  CHECK(ids.size() == 8);

  sim::PodStudySettings narrow = wide;
  narrow.min_diameter_mm = 2;
  narrow.max_diameter_mm = 2.5;
  narrow.min_depth_mm = 3.0;
  narrow.max_depth_mm = 3.5;
  narrow.progress = nullptr;
  const sim::PodStudy deep = sim::run_pod_study(cell, plan, narrow);
  CHECK(deep.false_calls == 0);
  for (const sim::PodInsert& insert : deep.inserts) {
    INFO(config::to_string(insert.defect.kind)
         << " " << insert.defect.size_mm << " mm at " << insert.defect.depth_mm << " mm");
    CHECK_FALSE(insert.hit);
    CHECK(insert.a_hat < deep.limits.decision);
  }

  // The same seed, the same study; pod.csv reads back as it was written.
  const sim::PodStudy again = sim::run_pod_study(cell, plan, narrow);
  CHECK(sim::pod_csv(again) == sim::pod_csv(deep));
  const std::vector<sim::PodInsert> read = sim::read_pod_csv(sim::pod_csv(shallow), "pod.csv");
  REQUIRE(read.size() == shallow.inserts.size());
  for (std::size_t i = 0; i < read.size(); ++i) {
    CHECK(read[i].defect.kind == shallow.inserts[i].defect.kind);
    CHECK(read[i].defect.size_mm == Approx(shallow.inserts[i].defect.size_mm).margin(1e-3));
    CHECK(read[i].a_hat == Approx(shallow.inserts[i].a_hat).margin(1e-4));
    CHECK(read[i].hit == shallow.inserts[i].hit);
  }
  // Every insert in the analysis, once, in its kind's band.
  const nlohmann::json analysis = sim::analyse_pod_study(shallow);
  std::size_t counted = 0;
  for (const auto& band : analysis["bands"]) counted += band["hit_miss"]["n"].get<std::size_t>();
  CHECK(counted == 8);
  CHECK(analysis["false_calls"]["per_m2"] == 0.0);
}

TEST_CASE("POD study: pod.csv that is not one is refused naming the line", "[pod]") {
  CHECK_THROWS_WITH(sim::read_pod_csv("kind,size\n", "x.csv"), Catch::Contains("x.csv:1: the header"));
  CHECK_THROWS_WITH(sim::read_pod_csv("kind,diameter_mm,depth_mm,a_hat,hit\nair_gap,3,1,2\n", "x.csv"),
                    Catch::Contains("x.csv:2: 4 columns"));
  CHECK_THROWS_WITH(sim::read_pod_csv("kind,diameter_mm,depth_mm,a_hat,hit\nslag,3,1,2,1\n", "x.csv"),
                    Catch::Contains("x.csv:2: unknown insert kind 'slag'"));
  CHECK_THROWS_WITH(sim::read_pod_csv("kind,diameter_mm,depth_mm,a_hat,hit\nair_gap,3x,1,2,1\n", "x.csv"),
                    Catch::Contains("must be numbers"));
  CHECK_THROWS_WITH(sim::read_pod_csv("kind,diameter_mm,depth_mm,a_hat,hit\nair_gap,3,1,2,2\n", "x.csv"),
                    Catch::Contains("hit must be 0 or 1"));
  CHECK_THROWS_WITH(sim::read_pod_csv("", "x.csv"), Catch::Contains("empty"));
}
