#include <catch2/catch.hpp>

#include <Eigen/Geometry>
#include <numbers>
#include <set>

#include "reconstruction/camera/pnp.hpp"
#include "reconstruction/camera/projection.hpp"
#include "reconstruction/plan/plan_generator.hpp"
#include "tests/support/synthetic.hpp"

using namespace thermocell;

namespace {

PlanRequest thesis_request() {
  PlanRequest r;
  r.camera = test::thesis_camera();
  r.standoff_mm = 550;
  r.overlap = 0.1;
  return r;
}

// What the plan promises, checked from the outside with the projector: every vertex
// inside some field's image less overlap / 2 at each side, and each field's points
// in distinct cells of the 3 x 3 grid within the margin.
// `all_nine`: every field gets its nine points (the surface fills every image).
void check_plan(const Mesh& mesh, const PlanRequest& r, const GeneratedPlan& plan, bool all_nine = true) {
  const MeshIndex index(mesh);
  FieldProjector projector(mesh, index);
  std::vector<bool> inner(mesh.vertex_count(), false);
  const double w = r.camera.width_px, h = r.camera.height_px;
  for (const auto& f : plan.fields) {
    const Rigid3d cam_from_part = f.plan.base_from_cam.inverse();
    for (const auto& v : projector.visible_vertices({r.camera, cam_from_part})) {
      if (v.u >= 0.05 * w - 0.5 && v.u <= 0.95 * w - 0.5 && v.v >= 0.05 * h - 0.5 && v.v <= 0.95 * h - 0.5) {
        inner[v.vertex] = true;
      }
    }
    const std::size_t points = f.plan.reference_points_in_part.size();
    if (all_nine) REQUIRE(points == 9);
    REQUIRE(points >= 4);
    std::set<int> cells;
    for (const auto& p : f.plan.reference_points_in_part) {
      const Eigen::Vector3d in_cam = cam_from_part * p;
      const Eigen::Vector2d uv = project(r.camera, in_cam);
      const double cu = (uv.x() + 0.5 - 0.15 * w) / (0.7 * w / 3);
      const double cv = (uv.y() + 0.5 - 0.15 * h) / (0.7 * h / 3);
      REQUIRE(cu >= 0);
      REQUIRE(cu < 3);
      REQUIRE(cv >= 0);
      REQUIRE(cv < 3);
      cells.insert(static_cast<int>(cv) * 3 + static_cast<int>(cu));
    }
    CHECK(cells.size() == points);
    // On the surface normal at the stand-off: the optical axis meets the surface
    // the stand-off away, square to it.
    const auto& depth = projector.depth_buffer();
    const int cu = static_cast<int>(std::lround(r.camera.cx)), cv = static_cast<int>(std::lround(r.camera.cy));
    INFO("field " << f.plan.id << " (row " << f.row << ", column " << f.column << ") at "
                  << f.plan.base_from_cam.translation().transpose());
    CHECK(depth.at(cu, cv) == Approx(r.standoff_mm).margin(0.5));
  }
  std::size_t missed = 0;
  for (bool seen : inner) missed += seen ? 0 : 1;
  CHECK(missed == 0);
}

}  // namespace

TEST_CASE("Plan generation covers the demo cylinder with overlapping fields on the normal", "[plan]") {
  const Mesh mesh = make_cylinder_sector(2000, 1000, 500, 2);
  const PlanRequest r = thesis_request();
  const GeneratedPlan plan = generate_fields(mesh, r);
  CHECK(plan.inner_covered_fraction == Approx(1.0));
  // 1000 x 500 mm with a 178 x 143 mm footprint, 10 % overlap: at least 7 x 4.
  CHECK(plan.columns >= 7);
  CHECK(plan.rows >= 4);
  CHECK(plan.fields.size() <= 40);
  check_plan(mesh, r, plan);
  for (const auto& f : plan.fields) {
    // The camera looks along the surface normal: at the crest of a cylinder whose
    // axis is y, its axis lies in the x-z plane.
    const Eigen::Vector3d axis = f.plan.base_from_cam.rotation_matrix().col(2);
    CHECK(std::abs(axis.y()) < 1e-3);
    // A 2 m radius bends the field out of its plane by a few tenths of a mm: enough
    // to leave the planar solver, and the points keep what there is.
    CHECK(f.points_depth_spread_mm > 0.25);
    CHECK(f.points_singular_value_ratio > kPlanarRatio);
  }
  // Serpentine: consecutive ids are grid neighbours.
  for (std::size_t i = 1; i < plan.fields.size(); ++i) {
    const auto& a = plan.fields[i - 1];
    const auto& b = plan.fields[i];
    CHECK(std::abs(a.row - b.row) + std::abs(a.column - b.column) == 1);
  }
}

TEST_CASE("Plan generation on a flat plate keeps the reference points on a regular grid", "[plan]") {
  const Mesh mesh = make_flat_plate(600, 300, 2);
  const PlanRequest r = thesis_request();
  const GeneratedPlan plan = generate_fields(mesh, r);
  CHECK(plan.columns == 4);  // ceil(600 / (178.5 * 0.9))
  CHECK(plan.rows == 3);     // ceil(300 / (143.1 * 0.9))
  check_plan(mesh, r, plan);
  for (const auto& f : plan.fields) {
    CHECK(f.points_depth_spread_mm < 1e-3);
    const auto& p = f.plan.reference_points_in_part;
    // Nothing to gain from moving off the cell centres: rows share y, columns x.
    for (int row = 0; row < 3; ++row) {
      CHECK(p[row * 3].y() == Approx(p[row * 3 + 2].y()).margin(2.1));
    }
    for (int col = 0; col < 3; ++col) {
      CHECK(p[col].x() == Approx(p[6 + col].x()).margin(2.1));
    }
  }
}

TEST_CASE("Plan generation does not depend on how the part lies in its coordinates", "[plan]") {
  // The plate standing upright (its normal along -y) and turned about that normal.
  Mesh mesh = make_flat_plate(600, 300, 2);
  const Eigen::Matrix3f turn = (Eigen::AngleAxisf(0.5f, Eigen::Vector3f::UnitY()) *
                                Eigen::AngleAxisf(static_cast<float>(std::numbers::pi / 2), Eigen::Vector3f::UnitX()))
                                   .toRotationMatrix();
  for (auto& v : mesh.vertices) v = turn * v + Eigen::Vector3f(100, 200, 300);
  for (auto& n : mesh.normals) n = turn * n;
  const PlanRequest r = thesis_request();
  const GeneratedPlan plan = generate_fields(mesh, r);
  CHECK(plan.columns == 4);
  CHECK(plan.rows == 3);
  check_plan(mesh, r, plan);
}

TEST_CASE("Plan generation on a dome tilts each camera onto the normal", "[plan]") {
  const Mesh mesh = make_dome_sector(1500, 700, 2);
  const PlanRequest r = thesis_request();
  const GeneratedPlan plan = generate_fields(mesh, r);
  // The patch's outline bulges in the plane; its corner fields see part surface in
  // only some of their nine cells.
  check_plan(mesh, r, plan, false);
  std::size_t nine = 0;
  for (const auto& f : plan.fields) nine += f.plan.reference_points_in_part.size() == 9 ? 1 : 0;
  CHECK(nine >= plan.fields.size() / 2);
  for (const auto& f : plan.fields) {
    // The normal of a sphere points away from its centre (0, 0, -1500).
    const Eigen::Vector3d position = f.plan.base_from_cam.translation();
    const Eigen::Vector3d axis = f.plan.base_from_cam.rotation_matrix().col(2);
    const Eigen::Vector3d outward = (position - Eigen::Vector3d(0, 0, -1500)).normalized();
    CHECK(axis.dot(-outward) > std::cos(0.5 * std::numbers::pi / 180));
  }
}

TEST_CASE("Plan generation unrolls a fuselage half barrel along its arc", "[plan]") {
  // The seed thesis' largest part: 4 m diameter, 2 m wide, half the barrel, at 1.1 m.
  const Mesh mesh = make_cylinder_sector(2000, std::numbers::pi * 2000, 2000, 8);
  PlanRequest r = thesis_request();
  r.standoff_mm = 1100;
  const GeneratedPlan plan = generate_fields(mesh, r);
  CHECK(plan.cylinder);
  // 6283 mm of arc with a 357 mm footprint at 10 % overlap: 20 columns at the least;
  // 2000 mm of axis with 286 mm: 8 rows.
  CHECK(plan.columns >= 20);
  CHECK(plan.columns <= 22);
  CHECK(plan.rows >= 8);
  CHECK(plan.rows <= 9);
  r.standoff_mm = 1100;
  const MeshIndex index(mesh);
  FieldProjector projector(mesh, index);
  std::vector<bool> seen(mesh.vertex_count(), false);
  for (const auto& f : plan.fields) {
    // Radial: the camera looks at the axis (y, through (0, 0, -2000)) from 1100 mm
    // outside the skin.
    const Eigen::Vector3d position = f.plan.base_from_cam.translation();
    const Eigen::Vector3d axis = f.plan.base_from_cam.rotation_matrix().col(2);
    const Eigen::Vector3d radial(position.x(), 0, position.z() + 2000);
    CHECK(radial.norm() == Approx(3100).margin(1.0));
    CHECK(axis.dot(-radial.normalized()) > std::cos(0.2 * std::numbers::pi / 180));
    CHECK(f.plan.reference_points_in_part.size() == 9);
    for (const auto& v : projector.visible_vertices({r.camera, f.plan.base_from_cam.inverse()})) seen[v.vertex] = true;
  }
  std::size_t missed = 0;
  for (bool s : seen) missed += s ? 0 : 1;
  CHECK(missed == 0);
}

TEST_CASE("Plan generation refuses what it cannot plan, saying why", "[plan]") {
  PlanRequest r = thesis_request();
  SECTION("a surface that turns away from its plane and is no cylinder") {
    // A hemisphere: its rim stands at 90 deg to the apex.
    const Mesh mesh = make_dome_sector(300, 0.98 * std::numbers::pi * 300, 4);
    CHECK_THROWS_WITH(generate_fields(mesh, r), Catch::Contains("away from its mean plane"));
  }
  SECTION("an overlap beyond half the image") {
    r.overlap = 0.6;
    CHECK_THROWS_WITH(generate_fields(make_flat_plate(300, 300, 5), r), Catch::Contains("overlap"));
  }
  SECTION("an empty mesh") {
    CHECK_THROWS_WITH(generate_fields(Mesh{}, r), Catch::Contains("empty"));
  }
}
