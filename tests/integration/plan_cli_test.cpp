#include <catch2/catch.hpp>

#include <map>

#include <nlohmann/json.hpp>
#include <numbers>

#include "config/load.hpp"
#include "reconstruction/mesh/mesh_io.hpp"
#include "tests/support/run_command.hpp"
#include "tests/support/temp_dir.hpp"

using nlohmann::json;
using namespace thermocell;
namespace fs = std::filesystem;

namespace {

std::string plan_tool() { return THERMOCELL_PLAN_BINARY; }
std::string camera_file() { return (test::source_dir() / "config/calibration/thesis-camera.yaml").string(); }

std::filesystem::path write_mesh(const test::TempDir& dir, const std::string& name, const Mesh& mesh) {
  const auto file = dir.path() / name;
  write_ply(file, mesh, mesh.vertices, {}, {}, {});
  return file;
}

// The summary is the program's last line.
json last_line_json(std::string out) {
  while (!out.empty() && out.back() == '\n') out.pop_back();
  const auto newline = out.rfind('\n');
  return json::parse(newline == std::string::npos ? out : out.substr(newline + 1));
}

}  // namespace

TEST_CASE("thermocell-plan covers a mesh file and writes a plan the daemon loads", "[cli][plan]") {
  test::TempDir dir;
  const auto mesh = write_mesh(dir, "plate.ply", make_flat_plate(600, 300, 2));
  const auto out = dir.path() / "plate-plan.yaml";
  const auto r = test::run_command(plan_tool() + " --mesh " + mesh.string() + " --camera " + camera_file() +
                                   " --standoff-mm 550 --overlap 0.1 -o " + out.string());
  INFO(r.out);
  REQUIRE(r.exit_code == 0);
  const json summary = last_line_json(r.out);
  CHECK(summary["fields"] == 12);
  CHECK(summary["inner_covered_fraction"].get<double>() == Approx(1.0));
  CHECK(summary["fields_planar_points"] == 12);  // a plate is flat: the planar solver

  const config::PlanConfig plan = config::load_plan(out);
  CHECK(plan.name == "plate");
  CHECK(plan.part.kind == config::PartConfig::Kind::MeshFile);
  CHECK(plan.part.mesh_file == mesh);
  CHECK(plan.field_order == config::FieldOrder::Spread);
  REQUIRE(plan.fields.size() == 12);
  for (const auto& f : plan.fields) CHECK(f.reference_points_in_part.size() == 9);
  CHECK(plan.lockin.size() == 3);
}

TEST_CASE("thermocell-plan keeps a template's settings and part", "[cli][plan]") {
  test::TempDir dir;
  const auto out = dir.path() / "demo-generated.yaml";
  const auto r = test::run_command(plan_tool() + " --template " +
                                   (test::source_dir() / "config/plans/demo.yaml").string() + " --camera " +
                                   camera_file() + " --points 4x3 -o " + out.string());
  INFO(r.out);
  REQUIRE(r.exit_code == 0);
  const config::PlanConfig demo = config::load_plan(test::source_dir() / "config/plans/demo.yaml");
  const config::PlanConfig plan = config::load_plan(out);
  CHECK(plan.name == demo.name);
  CHECK(plan.part.kind == config::PartConfig::Kind::CylinderSector);
  CHECK(plan.pose_method == demo.pose_method);
  // The material in full: conductivity and thickness set the detectable depth per insert kind.
  CHECK(plan.diffusivity_mm2_s == demo.diffusivity_mm2_s);
  CHECK(plan.conductivity_w_mk == demo.conductivity_w_mk);
  CHECK(plan.thickness_mm == demo.thickness_mm);
  REQUIRE(plan.lockin.size() == demo.lockin.size());
  CHECK(plan.lockin[0].frame_rate_hz == demo.lockin[0].frame_rate_hz);
  for (const auto& f : plan.fields) CHECK(f.reference_points_in_part.size() == 12);
}

// The shipped generated plans are what thermocell-plan writes from their parts
// with the options their comment names, so that the files show the tool's work and
// a change to the tool that moves their fields is seen.
static void check_regenerated(const std::string& plan_name, const std::string& part_args, config::PartConfig::Kind kind) {
  test::TempDir dir;
  const auto shipped_file = test::source_dir() / "config/plans" / (plan_name + ".yaml");
  const auto out = dir.path() / (plan_name + "-again.yaml");
  const auto r = test::run_command(plan_tool() + " " + part_args + " --camera " + camera_file() +
                                   " --standoff-mm 550 --overlap 0.1 --points 3x3 -o " + out.string());
  INFO(r.out);
  REQUIRE(r.exit_code == 0);
  const config::PlanConfig shipped = config::load_plan(shipped_file);
  const config::PlanConfig again = config::load_plan(out);
  CHECK(shipped.part.kind == kind);
  REQUIRE(again.fields.size() == shipped.fields.size());
  CHECK(shipped.fields.size() >= 12);
  for (std::size_t i = 0; i < shipped.fields.size(); ++i) {
    INFO("field " << shipped.fields[i].id);
    CHECK(again.fields[i].id == shipped.fields[i].id);
    CHECK(again.fields[i].reference_projectors == shipped.fields[i].reference_projectors);
    // The file holds the poses to 3 decimals (mm) and 6 (rotation).
    CHECK((again.fields[i].base_from_cam.translation() - shipped.fields[i].base_from_cam.translation()).norm() < 0.01);
    CHECK(again.fields[i].base_from_cam.rotation().angularDistance(shipped.fields[i].base_from_cam.rotation()) < 1e-4);
    REQUIRE(again.fields[i].reference_points_in_part.size() == shipped.fields[i].reference_points_in_part.size());
    for (std::size_t k = 0; k < shipped.fields[i].reference_points_in_part.size(); ++k) {
      CHECK((again.fields[i].reference_points_in_part[k] - shipped.fields[i].reference_points_in_part[k]).norm() < 0.01);
    }
  }
  const json summary = last_line_json(r.out);
  CHECK(summary["inner_covered_fraction"].get<double>() == Approx(1.0));
}

TEST_CASE("The shipped bulkhead plan is what thermocell-plan writes for its doubly curved part", "[cli][plan]") {
  check_regenerated("bulkhead", "--template " + (test::source_dir() / "config/plans/bulkhead.yaml").string(),
                    config::PartConfig::Kind::DomeSector);
}

TEST_CASE("The shipped STEP plan is what thermocell-plan writes for its STEP part", "[cli][plan][cad]") {
  const fs::path step = test::source_dir() / "config/parts/fuselage-window.step";
  check_regenerated("fuselage-window",
                    "--template " + (test::source_dir() / "config/plans/demo.yaml").string() + " --mesh " + step.string() +
                        " --name fuselage-window --cell " + (test::source_dir() / "config/cells/fuselage-window.yaml").string(),
                    config::PartConfig::Kind::MeshFile);
  const config::PlanConfig shipped = config::load_plan(test::source_dir() / "config/plans/fuselage-window.yaml");
  CHECK(fs::equivalent(shipped.part.mesh_file, step));
  CHECK(shipped.part.tessellation.chordal_tolerance_mm == 0.05);
  CHECK(shipped.part.tessellation.vertex_spacing_mm == 2);
  // No field looks at the window: each field's reference points lie on the part
  // (thermocell-plan places them on the mesh), none within the cut-out.
  for (const auto& f : shipped.fields) {
    for (const auto& p : f.reference_points_in_part) CHECK(std::hypot(p.x() + 220, p.y() - 120) > 60 - 0.1);
  }
}

TEST_CASE("The shipped fuselage plan shares its points between the cell's two projectors", "[cli][plan][cad]") {
  const config::PlanConfig shipped = config::load_plan(test::source_dir() / "config/plans/fuselage-window.yaml");
  std::map<std::string, int> points;
  for (const auto& f : shipped.fields) {
    REQUIRE(f.reference_projectors.size() == f.reference_points_in_part.size());
    for (const auto& name : f.reference_projectors) ++points[name];
  }
  // Neither projector reaches the whole panel: each draws a share.
  REQUIRE(points.size() == 2);
  CHECK(points["left"] > 50);
  CHECK(points["right"] > 50);
}

// A cell whose projectors reach only part of the plate: the plan is refused, naming
// the field and the point none reaches, and each projector's reason.
TEST_CASE("thermocell-plan --cell refuses a part its projectors do not reach, naming the field and point", "[cli][plan]") {
  test::TempDir dir;
  const std::string dialect = (test::source_dir() / "config/projectors/lap-default.yaml").string();
  const auto cell = dir.write("cell.yaml", "format: thermocell-cell-v1\nname: narrow\ndevices:\n  projectors:\n"
                                           "    - {name: only, mode: hardware, host: 192.0.2.30, port: 50000, dialect: " +
                                               dialect + ",\n       position_mm: [-200, 0, 2000], aim_mm: [-200, 0, 0], "
                                                         "field_of_view_deg: 10}\n");
  const auto plate = dir.write("plate.yaml", "format: thermocell-plan-v1\nname: plate\n"
                                             "part:\n  surface: {kind: flat_plate, length_mm: 600, width_mm: 300, vertex_spacing_mm: 5}\n"
                                             "material: {name: CFRP, diffusivity_mm2_s: 0.4}\npose_method: pnp\n"
                                             "robot: {base: 1, tool: 0, motion: ptp, speed_pct: 30}\n"
                                             "excitation: {offset_pct: 50, amplitude_pct: 40}\n"
                                             "lockin:\n  - {frequency_hz: 0.4, transient_periods: 4, measurement_periods: 5, frame_rate_hz: 4}\n"
                                             "fields:\n  - id: 1\n    base_from_cam: [0, 0, 550, 0, 0, 180]\n    reference_points_mm:\n"
                                             "      - [0, 0, 0]\n      - [10, 0, 0]\n      - [0, 10, 0]\n      - [10, 10, 0]\n");
  const auto out = dir.path() / "plan.yaml";
  const auto r = test::run_command(plan_tool() + " --template " + plate.string() + " --camera " + camera_file() +
                                   " --cell " + cell.string() + " -o " + out.string());
  INFO(r.out);
  CHECK(r.exit_code == 3);
  CHECK_THAT(r.out, Catch::Matches("(.|\n)*field [0-9]+: reference point [0-9]+ \\(-?[0-9.]+, -?[0-9.]+, -?[0-9.]+\\): "
                                   "the projector does not reach it: only: outside the field of view(.|\n)*"));
  CHECK_FALSE(fs::exists(out));

  // Without the cell the same part is planned.
  CHECK(test::run_command(plan_tool() + " --template " + plate.string() + " --camera " + camera_file() + " -o " + out.string())
            .exit_code == 0);
}

TEST_CASE("thermocell-plan refuses a broken STEP part naming the entity, and tessellation options without one", "[cli][plan][cad]") {
  test::TempDir dir;
  const fs::path broken = dir.write("broken.step",
      "ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION((''),'2;1');\nFILE_NAME('b','',(''),(''),'','','');\n"
      "FILE_SCHEMA(('AUTOMOTIVE_DESIGN'));\nENDSEC;\nDATA;\n#1=ADVANCED_FACE('',(#2),#3,.T.);\nENDSEC;\nEND-ISO-10303-21;\n");
  const auto r = test::run_command(plan_tool() + " --mesh " + broken.string() + " --camera " + camera_file() + " -o " +
                                   (dir.path() / "p.yaml").string());
  INFO(r.out);
  CHECK(r.exit_code == 2);
  CHECK(r.out.find("broken.step") != std::string::npos);
  CHECK(r.out.find("#1") != std::string::npos);
  const auto ply = write_mesh(dir, "plate.ply", make_flat_plate(600, 300, 2));
  const auto r2 = test::run_command(plan_tool() + " --mesh " + ply.string() + " --vertex-spacing-mm 3 --camera " + camera_file() +
                                    " -o " + (dir.path() / "p.yaml").string());
  CHECK(r2.exit_code == 2);
  CHECK(r2.out.find("STEP or IGES part only") != std::string::npos);
}

TEST_CASE("thermocell-plan refuses bad input and unplannable parts, saying why", "[cli][plan]") {
  test::TempDir dir;
  const std::string out = " -o " + (dir.path() / "plan.yaml").string();
  SECTION("a missing mesh is bad input, named") {
    const auto r = test::run_command(plan_tool() + " --mesh " + (dir.path() / "none.stl").string() + " --camera " +
                                     camera_file() + out);
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.out, Catch::Contains("none.stl"));
  }
  SECTION("a points grid that is not COLUMNSxROWS") {
    const auto mesh = write_mesh(dir, "plate.ply", make_flat_plate(300, 300, 5));
    const auto r = test::run_command(plan_tool() + " --mesh " + mesh.string() + " --camera " + camera_file() +
                                     " --points 3by3" + out);
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.out, Catch::Contains("--points"));
  }
  SECTION("a hemisphere is no height field: no plan, and why") {
    const auto mesh = write_mesh(dir, "hemisphere.ply", make_dome_sector(300, 0.98 * std::numbers::pi * 300, 4));
    const auto r = test::run_command(plan_tool() + " --mesh " + mesh.string() + " --camera " + camera_file() + out);
    CHECK(r.exit_code == 3);
    CHECK_THAT(r.out, Catch::Contains("away from its mean plane"));
    CHECK_FALSE(std::filesystem::exists(dir.path() / "plan.yaml"));
  }
}
