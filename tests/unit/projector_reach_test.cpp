// Which projector reaches a point of the part (reconstruction/plan/projector_reach.hpp),
// on parametric parts whose geometry gives the answer by hand.
#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>

#include "reconstruction/mesh/mesh.hpp"
#include "reconstruction/plan/projector_reach.hpp"

using namespace thermocell;

namespace {

ProjectorSite above(const char* name, double x, double height_mm, double fov_deg) {
  ProjectorSite s;
  s.name = name;
  s.position_mm = {x, 0, height_mm};
  s.axis = -Eigen::Vector3d::UnitZ();
  s.field_of_view_deg = fov_deg;
  s.min_range_mm = 500;
  s.max_range_mm = 5000;
  s.min_incidence_deg = 20;
  return s;
}

}  // namespace

TEST_CASE("A projector reaches a plate's points in its cone and range, and says why not elsewhere", "[reach]") {
  const Mesh plate = make_flat_plate(600, 400, 5);
  const ReachModel model(plate);
  // 2 m above x = -150, 20 degrees across: 352.7 mm round the point below it.
  const ProjectorSite left = above("left", -150, 2000, 20);
  const double radius = 2000 * std::tan(10 * std::numbers::pi / 180);

  const Reach below = model.reach(left, {-150, 0, 0});
  CHECK(below.reaches());
  CHECK(below.incidence_deg == Approx(90).margin(1e-6));
  CHECK(below.range_mm == Approx(2000));
  CHECK(model.reach(left, {-150 + radius - 2, 0, 0}).reaches());
  const Reach beyond = model.reach(left, {-150 + radius + 2, 0, 0});
  CHECK(beyond.verdict == ReachVerdict::OutsideFieldOfView);
  CHECK_THAT(beyond.describe(left), Catch::Contains("off axis") && Catch::Contains("half angle 10.0"));

  ProjectorSite near = left;
  near.max_range_mm = 1500;
  CHECK(model.reach(near, {-150, 0, 0}).verdict == ReachVerdict::OutOfRange);
  CHECK_THAT(model.reach(near, {-150, 0, 0}).describe(near), Catch::Contains("2000 mm, range 500-1500"));

  // Off the surface: a point 5 mm above the plate.
  CHECK(model.reach(left, {-150, 0, 5}).verdict == ReachVerdict::OffSurface);
  // From below the plate the beam meets its back.
  ProjectorSite under = left;
  under.position_mm.z() = -2000;
  under.axis = Eigen::Vector3d::UnitZ();
  CHECK(model.reach(under, {-150, 0, 0}).verdict == ReachVerdict::BackFacing);
}

TEST_CASE("A grazing beam is refused below the minimum incidence, at the angle the geometry gives", "[reach]") {
  const Mesh plate = make_flat_plate(600, 400, 5);
  const ReachModel model(plate);
  // Standing 1000 mm off to the side, 400 mm up: the beam meets (0, 0, 0) at atan(400 / 1000) = 21.8 degrees.
  ProjectorSite side = above("side", -1000, 400, 120);
  side.axis = Eigen::Vector3d(1000, 0, -400).normalized();
  const Reach r = model.reach(side, {0, 0, 0});
  CHECK(r.incidence_deg == Approx(std::atan(0.4) * 180 / std::numbers::pi).epsilon(1e-6));
  CHECK(r.reaches());
  side.min_incidence_deg = 25;
  CHECK(model.reach(side, {0, 0, 0}).verdict == ReachVerdict::TooGrazing);
}

TEST_CASE("A shell's own crest hides its far side from a low projector", "[reach]") {
  // A cylinder sector of 500 mm radius, 1200 mm of arc: its crest at z = 0, its
  // sides falling to z = -500 (1 - cos 68.75 deg) = -319 mm.
  const Mesh shell = make_cylinder_sector(500, 1200, 300, 5);
  const ReachModel model(shell);
  ProjectorSite low = above("low", -1500, 100, 120);
  low.axis = Eigen::Vector3d(1, 0, 0);
  low.min_incidence_deg = 0;
  const double angle = 0.8 * 600 / 500;  // rad, on the far side of the crest
  const Eigen::Vector3d far_side(500 * std::sin(angle), 0, 500 * std::cos(angle) - 500);
  CHECK(model.reach(low, far_side).verdict == ReachVerdict::Occluded);
  const Eigen::Vector3d near_side(-far_side.x(), 0, far_side.z());
  CHECK(model.reach(low, near_side).reaches());
}

TEST_CASE("Points go to the one projector that reaches them all, else each to the squarest, else none", "[reach]") {
  const Mesh plate = make_flat_plate(600, 400, 5);
  const ReachModel model(plate);
  const std::vector<ProjectorSite> sites{above("left", -150, 2000, 20), above("right", 150, 2000, 20)};

  // Both reach these; the left one meets them more squarely on the whole.
  const ProjectorAssignment shared = assign_projectors(model, sites, {{-100, 0, 0}, {-50, 50, 0}, {0, -50, 0}});
  REQUIRE_FALSE(shared.unreached);
  CHECK(shared.site_of_point == std::vector<std::size_t>{0, 0, 0});

  // No one reaches both ends: each end to its own.
  const ProjectorAssignment split = assign_projectors(model, sites, {{-250, 0, 0}, {250, 0, 0}});
  REQUIRE_FALSE(split.unreached);
  CHECK(split.site_of_point == std::vector<std::size_t>{0, 1});
  const FigureReach line = figure_reach(model, sites, {{-250, 0, 0}, {250, 0, 0}});
  CHECK_FALSE(line.site);
  CHECK_THAT(line.problem, Catch::Contains("no one projector"));

  // With 10 degree cones (175 mm round each), (0, 190) is outside both: the first
  // such point, with each projector's reason.
  const std::vector<ProjectorSite> narrow{above("left", -150, 2000, 10), above("right", 150, 2000, 10)};
  const ProjectorAssignment none = assign_projectors(model, narrow, {{0, 0, 0}, {0, 190, 0}, {-290, 190, 0}});
  REQUIRE(none.unreached);
  CHECK(none.unreached->point == 1);
  CHECK(none.site_of_point.empty());
  const std::string why = describe_unreached(narrow, none.unreached->per_site);
  CHECK_THAT(why, Catch::StartsWith("no projector reaches it: left: outside the field of view"));
  CHECK_THAT(why, Catch::Contains("; right: outside the field of view"));
}
