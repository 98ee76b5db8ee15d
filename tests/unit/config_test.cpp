#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>
#include <functional>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "core/error.hpp"
#include "config/load.hpp"
#include "config/part_mesh.hpp"
#include "config/reach_check.hpp"
#include "config/standard.hpp"
#include "reconstruction/geometry/frames.hpp"
#include "tests/support/temp_dir.hpp"

namespace fs = std::filesystem;
using thermocell::ConfigError;
using namespace thermocell::config;

namespace {

std::string read_text(const fs::path& file) {
  std::ifstream in(file);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The demo plan's text without its POD study (which it names relative to its
// folder), for a test that writes it elsewhere.
std::string demo_plan_text() {
  std::string text = read_text(thermocell::test::source_dir() / "config/plans/demo.yaml");
  const std::string line = "pod: ../pod/demo/pod.json\n";
  const auto at = text.find(line);
  REQUIRE(at != std::string::npos);
  return text.erase(at, line.size());
}

// A copy of the shipped config/ tree that a test may break.
class ConfigTree {
 public:
  ConfigTree() {
    fs::create_directories(root());
    for (const char* sub : {"cells", "plans", "scenes", "calibration", "lamps", "projectors", "parts", "standards"}) {
      fs::copy(thermocell::test::source_dir() / "config" / sub, root() / sub, fs::copy_options::recursive);
    }
    // The demo plan's POD study: its numbers, not its plots.
    fs::create_directories(root() / "pod/demo");
    fs::copy(thermocell::test::source_dir() / "config/pod/demo/pod.json", root() / "pod/demo/pod.json");
  }
  fs::path root() const { return dir_.path() / "config"; }
  fs::path file(const std::string& rel) const { return root() / rel; }

  // Replaces the one occurrence of `from` and returns the 1-based line it was on.
  int replace(const std::string& rel, const std::string& from, const std::string& to) const {
    std::string text = read_text(file(rel));
    const auto at = text.find(from);
    REQUIRE(at != std::string::npos);
    REQUIRE(text.find(from, at + 1) == std::string::npos);
    text.replace(at, from.size(), to);
    dir_.write("config/" + rel, text);
    return line_of(text, at);
  }
  int line_of(const std::string& rel, const std::string& what) const {
    const std::string text = read_text(file(rel));
    const auto at = text.find(what);
    REQUIRE(at != std::string::npos);
    return line_of(text, at);
  }

 private:
  static int line_of(const std::string& text, std::size_t at) {
    return 1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(at), '\n'));
  }
  thermocell::test::TempDir dir_;
};

ConfigError error_of(const std::function<void()>& load) {
  try {
    load();
  } catch (const ConfigError& e) {
    return e;
  }
  FAIL("expected a ConfigError");
  throw;
}

}  // namespace

TEST_CASE("The shipped demo cell loads with every plan, the scene and the calibration", "[config]") {
  const CellConfig cell = load_cell(thermocell::test::source_dir() / "config/cells/demo.yaml");
  CHECK(cell.name == "demo-cell");
  CHECK(cell.all_simulated());
  CHECK(cell.robot.eki.port == 54600);
  CHECK(cell.robot.rsi_cycle_ms == 4);
  CHECK(cell.lamps.profile == LampsConfig::Profile::Generator);
  CHECK(cell.lamps.response_timeout_ms == 2500);  // the 40x clock's 62 ms of real time
  REQUIRE(cell.projectors.size() == 1);
  CHECK(cell.projectors[0].max_alignment_residual_mm == 0.4);  // default
  CHECK(cell.clock.kind == ClockConfig::Kind::Scaled);
  CHECK(cell.clock.scale == 40);
  CHECK(cell.calibration.intrinsics.fx == 1972.26);
  CHECK(cell.calibration.intrinsics.k2 == -3.90877);
  const auto hand_eye = thermocell::to_kuka(cell.calibration.flange_from_cam);
  CHECK(hand_eye.z_mm == Approx(705.076));
  CHECK(hand_eye.a_deg == Approx(150.584));
  CHECK(cell.storage.jobs_root.is_absolute());
  REQUIRE(cell.plans.size() == 1);
  const PlanConfig& plan = cell.plans[0].plan;
  CHECK(plan.fields.size() == 30);
  for (const auto& field : plan.fields) CHECK(field.reference_points_in_part.size() == 9);
  REQUIRE(plan.lockin.size() == 3);
  CHECK(plan.lockin[0].frequency_hz == 0.4);
  CHECK(plan.lockin[0].transient_periods == 4);
  CHECK(plan.lockin[2].measurement_periods == 3);
  CHECK(plan.part.kind == PartConfig::Kind::CylinderSector);
  REQUIRE(cell.scene.has_value());
  CHECK(cell.scene->defects.size() == 8);
  CHECK(cell.scene->camera.true_intrinsics.width_px == 640);
}

TEST_CASE("Every field of the demo plan looks at its reference points from 550 mm", "[config]") {
  const PlanConfig plan = load_plan(thermocell::test::source_dir() / "config/plans/demo.yaml");
  for (const auto& field : plan.fields) {
    const thermocell::Rigid3d cam_from_part = field.base_from_cam.inverse();
    // The centre point (index 4) lies on the optical axis at the standoff.
    const Eigen::Vector3d centre = cam_from_part * field.reference_points_in_part[4];
    CHECK(centre.head<2>().norm() < 1e-2);
    CHECK(centre.z() == Approx(550).margin(1e-2));
    for (const auto& p : field.reference_points_in_part) CHECK((cam_from_part * p).z() > 500);
  }
}

TEST_CASE("A saved plan loads back as it was, a mesh file named relative to the plan", "[config]") {
  PlanConfig plan = load_plan(thermocell::test::source_dir() / "config/plans/demo.yaml");
  thermocell::test::TempDir dir;
  const auto file = dir.path() / "saved.yaml";
  save_plan(file, plan, "round trip\nof the demo plan");
  const PlanConfig back = load_plan(file);
  CHECK(back.name == plan.name);
  CHECK(back.part.kind == plan.part.kind);
  CHECK(back.part.radius_mm == plan.part.radius_mm);
  CHECK(back.part.length_mm == plan.part.length_mm);
  CHECK(back.material == plan.material);
  CHECK(back.diffusivity_mm2_s == plan.diffusivity_mm2_s);
  CHECK(back.pose_method == plan.pose_method);
  CHECK(back.field_order == plan.field_order);
  CHECK(back.robot.base_number == plan.robot.base_number);
  CHECK(back.excitation.amplitude_pct == plan.excitation.amplitude_pct);
  REQUIRE(back.lockin.size() == plan.lockin.size());
  for (std::size_t i = 0; i < plan.lockin.size(); ++i) {
    CHECK(back.lockin[i].frequency_hz == plan.lockin[i].frequency_hz);
    CHECK(back.lockin[i].measurement_periods == plan.lockin[i].measurement_periods);
    CHECK(back.lockin[i].frame_rate_hz == plan.lockin[i].frame_rate_hz);
  }
  REQUIRE(back.fields.size() == plan.fields.size());
  for (std::size_t i = 0; i < plan.fields.size(); ++i) {
    const auto& a = plan.fields[i];
    const auto& b = back.fields[i];
    CHECK(b.id == a.id);
    CHECK((b.base_from_cam.translation() - a.base_from_cam.translation()).norm() < 1e-3);
    CHECK(thermocell::rotation_angle_between(b.base_from_cam, a.base_from_cam) < 1e-5);
    REQUIRE(b.reference_points_in_part.size() == a.reference_points_in_part.size());
    for (std::size_t j = 0; j < a.reference_points_in_part.size(); ++j) {
      CHECK((b.reference_points_in_part[j] - a.reference_points_in_part[j]).norm() < 1e-3);
    }
  }

  // A mesh part: the file is named relative to the plan, so both can move together.
  const auto mesh = dir.write("meshes/part.stl", "solid empty\nendsolid empty\n");
  plan.part = {};
  plan.part.kind = PartConfig::Kind::MeshFile;
  plan.part.mesh_file = mesh;
  std::filesystem::create_directories(dir.path() / "plans");
  save_plan(dir.path() / "plans/mesh-plan.yaml", plan, "");
  std::ifstream in(dir.path() / "plans/mesh-plan.yaml");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  CHECK(text.find("mesh: ../meshes/part.stl") != std::string::npos);
  CHECK(load_plan(dir.path() / "plans/mesh-plan.yaml").part.mesh_file == mesh.lexically_normal());
}

TEST_CASE("A plan's CAD overlays: read with the plan, saved relative to it, a bad one refused naming both files", "[config]") {
  thermocell::test::TempDir dir;
  dir.write("overlays/welds.csv", "point,weld 1,10,20,0\npoint,weld 2,30,20,0\n");
  std::string text = demo_plan_text();
  text += "overlays: [overlays/welds.csv]\n";
  const fs::path file = dir.write("plan.yaml", text);
  const PlanConfig plan = load_plan(file);
  REQUIRE(plan.overlays.size() == 1);
  CHECK(plan.overlays[0].points.size() == 2);
  CHECK(plan.overlays[0].file == (dir.path() / "overlays/welds.csv").lexically_normal());
  fs::create_directories(dir.path() / "saved");
  save_plan(dir.path() / "saved/plan.yaml", plan, "");
  CHECK_THAT(read_text(dir.path() / "saved/plan.yaml"), Catch::Contains("../overlays/welds.csv"));
  const PlanConfig back = load_plan(dir.path() / "saved/plan.yaml");
  REQUIRE(back.overlays.size() == 1);
  CHECK(back.overlays[0].points[1].at == Eigen::Vector3d(30, 20, 0));

  dir.write("overlays/welds.csv", "point,weld 1,10,20\n");
  try {
    load_plan(file);
    FAIL("a bad overlay was accepted");
  } catch (const ConfigError& e) {
    CHECK_THAT(std::string(e.what()), Catch::Contains("plan.yaml:") && Catch::Contains("overlays[0]") &&
                                          Catch::Contains("welds.csv: line 1: expected kind,name,x,y,z"));
  }
}

TEST_CASE("The example hardware cell loads", "[config]") {
  const CellConfig cell = load_cell(thermocell::test::source_dir() / "config/cells/kuka-cell.example.yaml");
  CHECK_FALSE(cell.any_simulated());
  CHECK(cell.realtime.policy == RealtimeConfig::Policy::Enforce);
  REQUIRE(cell.camera.features.size() == 1);
  CHECK(cell.camera.features[0].first == "IRFormat");
  CHECK_FALSE(cell.scene.has_value());
}

TEST_CASE("describe() prints the resolved configuration with derived depths", "[config]") {
  const CellConfig cell = load_cell(thermocell::test::source_dir() / "config/cells/demo.yaml");
  const std::string text = describe(cell);
  CHECK_THAT(text, Catch::Contains("fields: 30"));
  CHECK_THAT(text, Catch::Contains("diffusion_length_mm: 0.564"));
  const YAML::Node printed = YAML::Load(text);
  CHECK(printed["devices"]["robot"]["eki"]["port"].as<int>() == 54600);
  CHECK(printed["devices"]["lamps"]["max_on_time_s"].as<double>() == 1800);  // a default, resolved
  CHECK_THAT(text, Catch::Contains(cell.storage.jobs_root.string()));
}

TEST_CASE("Bad configuration files name file, line, key and what was expected", "[config]") {
  ConfigTree tree;
  const fs::path cell = tree.file("cells/demo.yaml");

  SECTION("an unknown key") {
    const int line = tree.replace("cells/demo.yaml", "response_timeout_ms: 2500", "response_timeout_msec: 2500");
    const ConfigError e = error_of([&] { load_cell(cell); });
    CHECK(e.file() == cell);
    CHECK(e.line() == line);
    CHECK(e.column() == 5);
    CHECK(e.key() == "devices.lamps.response_timeout_msec");
    CHECK_THAT(e.problem(), Catch::StartsWith("unknown key (known here: "));
    CHECK_THAT(e.problem(), Catch::Contains("response_timeout_ms"));
    CHECK_THAT(std::string(e.what()), Catch::StartsWith(cell.string() + ":" + std::to_string(line) + ":5: "));
  }
  SECTION("a port out of range") {
    const int line = tree.replace("cells/demo.yaml", "port: 15020", "port: 70000");
    const ConfigError e = error_of([&] { load_cell(cell); });
    CHECK(e.line() == line);
    CHECK(e.key() == "devices.lamps.port");
    CHECK(e.problem() == "expected a whole number in [1, 65535], got 70000");
  }
  SECTION("a word where a number belongs") {
    const int line = tree.replace("cells/demo.yaml", "scale: 40", "scale: fast");
    const ConfigError e = error_of([&] { load_cell(cell); });
    CHECK(e.line() == line);
    CHECK(e.key() == "clock.scale");
    CHECK(e.problem() == "expected a number in [1, 10000], got 'fast'");
  }
  SECTION("a simulated device off loopback") {
    const int line = tree.replace("cells/demo.yaml", "host: 127.0.0.1\n      port: 15022", "host: 192.0.2.7\n      port: 15022");
    const ConfigError e = error_of([&] { load_cell(cell); });
    CHECK(e.line() == line);
    CHECK(e.key() == "devices.projectors[0].host");
    CHECK(e.problem() == "a simulated device must be on loopback (127.0.0.0/8 or ::1), got '192.0.2.7'");
  }
  SECTION("a missing required key") {
    tree.replace("cells/demo.yaml", "  hand_eye: ../calibration/thesis-hand-eye.yaml\n", "");
    const ConfigError e = error_of([&] { load_cell(cell); });
    // A missing key is reported where its mapping starts.
    CHECK(e.line() == tree.line_of("cells/demo.yaml", "  intrinsics: ../calibration"));
    CHECK(e.key() == "calibration.hand_eye");
    CHECK(e.problem() == "missing (required key)");
  }
  SECTION("a duplicated key") {
    const int line = tree.replace("cells/demo.yaml", "  level: info\n", "  level: info\n  level: debug\n");
    const ConfigError e = error_of([&] { load_cell(cell); });
    CHECK(e.line() == line + 1);
    CHECK(e.key() == "logging.level");
    CHECK(e.problem() == "duplicate key");
  }
  SECTION("a YAML syntax error") {
    const int line = tree.replace("cells/demo.yaml", "name: demo-cell", "name: [demo-cell");
    const ConfigError e = error_of([&] { load_cell(cell); });
    CHECK(e.line() >= line);
    CHECK_THAT(e.problem(), Catch::StartsWith("YAML syntax error: "));
  }
  SECTION("a projector dialect with a placeholder the driver does not fill") {
    const int line = tree.replace("projectors/lap-default.yaml", "\"BLANK\"", "\"BLANK {power}\"");
    const ConfigError e = error_of([&] { load_cell(cell); });
    CHECK(e.file() == tree.file("projectors/lap-default.yaml"));
    CHECK(e.line() == line);
    CHECK(e.key() == "commands.blank");
    CHECK(e.problem() == "unknown placeholder {power} in 'BLANK {power}'");
  }
  SECTION("a projector dialect with a reply pattern that does not compile") {
    tree.replace("projectors/lap-default.yaml", "\"^OK ALIGN ([0-9.]+)$\"", "\"^OK ALIGN ([0-9.]+$\"");
    const ConfigError e = error_of([&] { load_cell(cell); });
    CHECK(e.file() == tree.file("projectors/lap-default.yaml"));
    CHECK_THAT(e.problem(), Catch::Contains("reply pattern 'alignment'"));
  }
  SECTION("an RSI correction above the robot's POSCORR limit") {
    const int line = tree.replace("cells/demo.yaml", "sensor_type: ImFree}", "sensor_type: ImFree, max_correction_mm: 6}");
    const ConfigError e = error_of([&] { load_cell(cell); });
    CHECK(e.line() == line);
    CHECK(e.key() == "devices.robot.rsi.max_correction_mm");
    CHECK(e.problem() == "expected a number in [0, 5], got 6");
  }
  SECTION("a scaled clock on hardware") {
    tree.replace("cells/demo.yaml", "  robot:\n    mode: simulated", "  robot:\n    mode: hardware");
    const ConfigError e = error_of([&] { load_cell(cell); });
    CHECK(e.key() == "clock.kind");
    CHECK(e.problem() == "a scaled clock needs every device simulated");
  }
  SECTION("a plan file that does not exist") {
    const int line = tree.replace("cells/demo.yaml", "../plans/demo.yaml", "../plans/missing.yaml");
    const ConfigError e = error_of([&] { load_cell(cell); });
    CHECK(e.line() == line);
    CHECK(e.key() == "plans[0].file");
    CHECK(e.problem() == "expected an existing file, but '" + (tree.root() / "plans/missing.yaml").string() +
                             "' is not one");
  }
  SECTION("an error inside a plan names the plan file") {
    const int line = tree.replace("plans/demo.yaml", "frame_rate_hz: 4}", "frame_rate_hz: 3}");
    const ConfigError e = error_of([&] { load_cell(cell); });
    CHECK(e.file() == tree.file("plans/demo.yaml"));
    CHECK(e.line() == line);
    CHECK(e.key() == "lockin[0].frame_rate_hz");
    CHECK(e.problem() == "gives fewer than 10 frames per period at 0.4 Hz");
  }
  SECTION("a not-a-number in the camera calibration") {
    const int line = tree.replace("calibration/thesis-camera.yaml", "fx: 1972.26", "fx: .nan");
    const ConfigError e = error_of([&] { load_cell(cell); });
    CHECK(e.file() == tree.file("calibration/thesis-camera.yaml"));
    CHECK(e.line() == line);
    CHECK(e.key() == "fx");
    CHECK(e.problem() == "expected a number in [1, 1e+06], got '.nan'");
  }
  SECTION("a defect deeper than the part") {
    const int line = tree.replace("scenes/demo.yaml", "depth_mm: 3.6", "depth_mm: 4.5");
    const ConfigError e = error_of([&] { load_cell(cell); });
    CHECK(e.file() == tree.file("scenes/demo.yaml"));
    CHECK(e.line() == line);
    CHECK(e.key() == "defects[6].depth_mm");
    CHECK(e.problem() == "must be less than the material thickness (4 mm)");
  }
}

TEST_CASE("Every shipped cell's projectors reach every reference point of its plans", "[config][reach]") {
  for (const char* name : {"demo", "bulkhead", "fuselage-window"}) {
    INFO(name);
    const CellConfig cell = load_cell(thermocell::test::source_dir() / "config/cells" / (std::string(name) + ".yaml"));
    CHECK_NOTHROW(check_projector_reach(cell));
  }
}

TEST_CASE("A plan's points that their projector does not reach are refused naming plan, field, point and why", "[config][reach]") {
  ConfigTree tree;
  const fs::path cell = tree.file("cells/fuselage-window.yaml");
  const std::string field_1 = "reference_projectors: [left, left, left, left, left, left, left, left, left]\n  - id: 2\n";
  // The STEP part meshed once (2 s here, longer under a sanitizer); each case then
  // checks its plan on it as check_projector_reach does.
  static const thermocell::Mesh mesh = build_part_mesh(load_plan(tree.file("plans/fuselage-window.yaml")).part);
  const auto problems_with = [&](const std::string& projectors) {
    tree.replace("plans/fuselage-window.yaml", field_1, projectors + "\n  - id: 2\n");
    return reach_problems(load_plan(tree.file("plans/fuselage-window.yaml")), load_cell_projectors(cell), mesh);
  };
  SECTION("the far projector, refused with the plan file") {
    tree.replace("plans/fuselage-window.yaml", field_1,
                 "reference_projectors: [left, right, left, left, left, left, left, left, left]\n  - id: 2\n");
    const ConfigError e = error_of([&] { check_projector_reach(load_cell(cell)); });
    CHECK(e.file() == tree.file("plans/fuselage-window.yaml"));
    CHECK(e.problem() == "field 1: reference_points_mm[1] (-423.030, -156.250, -45.251): projector 'right' does not "
                         "reach it: outside the field of view (19.2 deg off axis, half angle 15.0)");
  }
  SECTION("a projector the cell does not have") {
    const auto problems = problems_with("reference_projectors: [left, left, middle, left, left, left, left, left, left]");
    REQUIRE(problems.size() == 1);
    CHECK_THAT(problems[0], Catch::StartsWith("field 1: reference_points_mm[2]") &&
                                Catch::EndsWith("names projector 'middle', which the cell does not have (it has 'left', 'right')"));
  }
  SECTION("no names in a cell of two") {
    tree.replace("plans/fuselage-window.yaml", "    " + field_1, "  - id: 2\n");
    const auto problems =
        reach_problems(load_plan(tree.file("plans/fuselage-window.yaml")), load_cell_projectors(cell), mesh);
    REQUIRE(problems.size() == 1);
    CHECK_THAT(problems[0], Catch::StartsWith("field 1: the cell has 2 projectors ('left', 'right'): reference_projectors "
                                              "must name one per point"));
  }
  SECTION("every point of a field to the other side") {
    const auto problems = problems_with("reference_projectors: [right, right, right, right, right, right, right, right, right]");
    CHECK(problems.size() == 9);
  }
  SECTION("as many names as points, read with the plan") {
    const int line = tree.replace("plans/fuselage-window.yaml", field_1, "reference_projectors: [left]\n  - id: 2\n");
    const ConfigError e = error_of([&] { load_plan(tree.file("plans/fuselage-window.yaml")); });
    CHECK(e.line() == line);
    CHECK(e.problem() == "names 1 projectors for 9 reference points");
  }
  SECTION("a projector name twice in the cell") {
    const int line = tree.replace("cells/fuselage-window.yaml", "- name: right", "- name: left");
    const ConfigError e = error_of([&] { load_cell(cell); });
    CHECK(e.line() == line);
    CHECK(e.problem() == "projector name 'left' appears twice");
  }
  SECTION("a single projector that cannot see the part") {
    tree.replace("cells/demo.yaml", "aim_mm: [0, 0, 0]", "aim_mm: [3000, 0, 3000]");
    const ConfigError e = error_of([&] { check_projector_reach(load_cell(tree.file("cells/demo.yaml"))); });
    CHECK(e.file() == tree.file("plans/demo.yaml"));
    CHECK_THAT(e.problem(), Catch::Contains("projector 'projector' does not reach it: outside the field of view") &&
                                Catch::Contains("more)"));
  }
}

TEST_CASE("The plant's MQTT broker: read with its defaults, a name or a wildcard prefix refused", "[config][mqtt]") {
  ConfigTree tree;
  const fs::path cell = tree.file("cells/kuka-cell.example.yaml");
  const CellConfig loaded = load_cell(cell);
  REQUIRE(loaded.plant.mqtt);
  CHECK(loaded.plant.mqtt->host == "192.0.2.50");
  CHECK(loaded.plant.mqtt->keepalive_s == 30);
  CHECK_FALSE(load_cell(tree.file("cells/demo.yaml")).plant.mqtt);
  SECTION("a host name") {
    const int line = tree.replace("cells/kuka-cell.example.yaml", "host: 192.0.2.50", "host: broker.plant.local");
    const ConfigError e = error_of([&] { load_cell(cell); });
    CHECK(e.line() == line);
    CHECK(e.key() == "plant.mqtt.host");
    CHECK(e.problem() == "expected an IP address, got 'broker.plant.local'");
  }
  SECTION("a wildcard in the topic prefix") {
    tree.replace("cells/kuka-cell.example.yaml", "    port: 1883\n", "    port: 1883\n    topic_prefix: plant/#\n");
    const ConfigError e = error_of([&] { load_cell(cell); });
    CHECK(e.key() == "plant.mqtt.topic_prefix");
    CHECK(e.problem() == "must not hold the wildcards + or #");
  }
}

TEST_CASE("The live page: on in the demo cell, off unless set, its address checked", "[config][web]") {
  ConfigTree tree;
  const fs::path cell = tree.file("cells/demo.yaml");
  const CellConfig loaded = load_cell(cell);
  REQUIRE(loaded.web);
  CHECK(loaded.web->address == "127.0.0.1");
  CHECK(loaded.web->port == 8080);
  CHECK(loaded.web->max_clients == 32);
  CHECK_FALSE(load_cell(tree.file("cells/kuka-cell.example.yaml")).web);
  const auto refused = [&](const std::string& listen) {
    tree.replace("cells/demo.yaml", "listen: 127.0.0.1:8080", "listen: " + listen);
    const ConfigError e = error_of([&] { load_cell(cell); });
    CHECK(e.key() == "web.listen");
    return e.problem();
  };
  SECTION("a host name") { CHECK(refused("localhost:8080") == "expected an IP address before the port, got 'localhost'"); }
  SECTION("no port") { CHECK(refused("127.0.0.1") == "expected IP:PORT, got '127.0.0.1'"); }
  SECTION("a port out of range") { CHECK(refused("127.0.0.1:70000") == "expected a port in [1, 65535] after the colon, got '70000'"); }
  SECTION("IPv6 in brackets") {
    tree.replace("cells/demo.yaml", "listen: 127.0.0.1:8080", "listen: \"[::1]:8081\"");
    const CellConfig v6 = load_cell(cell);
    CHECK(v6.web->address == "::1");
    CHECK(v6.web->port == 8081);
  }
}

TEST_CASE("Plan rules: excitation, points per field, unique ids, file kind", "[config]") {
  ConfigTree tree;
  const fs::path plan = tree.file("plans/demo.yaml");

  SECTION("amplitude above offset would ask for negative power") {
    tree.replace("plans/demo.yaml", "amplitude_pct: 40", "amplitude_pct: 60");
    const ConfigError e = error_of([&] { load_plan(plan); });
    CHECK(e.key() == "excitation.amplitude_pct");
    CHECK(e.problem() == "must not exceed offset_pct (the lamps cannot go below 0 %)");
  }
  SECTION("PnP needs four reference points") {
    const std::string first_field_points =
        "      - [-479.937, -229.000, -58.439]\n      - [-413.659, -229.000, -43.246]\n"
        "      - [-346.904, -229.000, -30.315]\n      - [-479.937, -175.000, -58.439]\n"
        "      - [-413.659, -175.000, -43.246]\n      - [-346.904, -175.000, -30.315]\n";
    tree.replace("plans/demo.yaml", first_field_points, "");
    const ConfigError e = error_of([&] { load_plan(plan); });
    CHECK(e.key() == "fields[0].reference_points_mm");
    CHECK(e.problem() == "pose_method pnp needs at least 4 reference points per field, got 3");
  }
  SECTION("field ids are unique") {
    const int line = tree.replace("plans/demo.yaml", "  - id: 2\n", "  - id: 1\n");
    const ConfigError e = error_of([&] { load_plan(plan); });
    CHECK(e.line() == line);
    CHECK(e.key() == "fields[1].id");
    CHECK(e.problem() == "field id 1 appears twice");
  }
  SECTION("a scene is not a plan") {
    const ConfigError e = error_of([&] { load_plan(tree.file("scenes/demo.yaml")); });
    CHECK(e.key() == "format");
    CHECK(e.problem() == "expected 'thermocell-plan-v1', got 'thermocell-scene-v1' (is this the right kind of file?)");
  }
  SECTION("an empty file") {
    thermocell::test::TempDir dir;
    const auto empty = dir.write("empty.yaml", "");
    const ConfigError e = error_of([&] { load_plan(empty); });
    CHECK(e.key() == "(top level)");
    CHECK(e.problem() == "expected a mapping of keys, got nothing");
  }
  SECTION("a file that is not there") {
    const ConfigError e = error_of([&] { load_plan(tree.file("plans/nothing.yaml")); });
    CHECK(e.line() == 0);
    CHECK(e.problem() == "cannot open the file");
  }
}

TEST_CASE("Camera files: ours round-trip, OpenCV's FileStorage layout is read", "[config][camera]") {
  thermocell::test::TempDir dir;
  const auto shipped = load_intrinsics(thermocell::test::source_dir() / "config/calibration/thesis-camera.yaml");
  const auto ours = dir.path() / "camera.yaml";
  save_intrinsics(ours, shipped, 0.076, "round trip");
  const auto back = load_intrinsics(ours);
  CHECK(back.fx == shipped.fx);
  CHECK(back.cy == shipped.cy);
  CHECK(back.k2 == shipped.k2);
  CHECK(back.p2 == shipped.p2);
  CHECK(back.width_px == 640);
  CHECK_FALSE(fs::exists(dir.path() / "camera.yaml.tmp"));

  const auto opencv = dir.write("opencv.yml",
                                "%YAML:1.0\n---\nimage_width: 640\nimage_height: 512\n"
                                "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                                "   data: [ 1972.26, 0., 311.07, 0., 1967.29, 250.61, 0., 0., 1. ]\n"
                                "distortion_coefficients: !!opencv-matrix\n   rows: 5\n   cols: 1\n   dt: d\n"
                                "   data: [ -0.25504, -3.90877, 0.00015, -0.00021, 0. ]\n");
  const auto read = load_intrinsics(opencv);
  CHECK(read.fx == 1972.26);
  CHECK(read.fy == 1967.29);
  CHECK(read.cx == 311.07);
  CHECK(read.k2 == -3.90877);
  CHECK(read.p2 == -0.00021);
  CHECK(read.height_px == 512);

  const auto broken = dir.write("broken.yml", "%YAML:1.0\n---\nimage_width: 640\nimage_height: 512\n");
  const ConfigError e = error_of([&] { load_intrinsics(broken); });
  CHECK(e.key() == "camera_matrix");
  CHECK(e.problem() == "missing or too small (OpenCV FileStorage layout)");
}

TEST_CASE("Lamp register maps: both shipped profiles load, overlaps and mismatches are refused", "[config][lamps]") {
  const auto setpoint = load_lamp_registers(thermocell::test::source_dir() / "config/lamps/thyristor-setpoint.yaml");
  CHECK(setpoint.profile == thermocell::LampRegisterMap::Profile::Setpoint);
  CHECK(setpoint.power_setpoint.scale == Approx(100.0 / 4096));
  CHECK_FALSE(setpoint.frequency_hz.has_value());
  CHECK(setpoint.span() == 4);
  const auto generator = load_lamp_registers(thermocell::test::source_dir() / "config/lamps/sine-generator.yaml");
  REQUIRE(generator.frequency_hz.has_value());
  CHECK(generator.frequency_hz->type == thermocell::modbus::ValueType::U32);
  CHECK(generator.span() == 16);

  ConfigTree tree;
  SECTION("overlapping registers") {
    tree.replace("lamps/sine-generator.yaml", "amplitude_pct: {address: 12,", "amplitude_pct: {address: 11,");
    const ConfigError e = error_of([&] { load_lamp_registers(tree.file("lamps/sine-generator.yaml")); });
    CHECK(e.key() == "registers");
    CHECK(e.problem() == "register 11 is used by both frequency_hz and amplitude_pct");
  }
  SECTION("a setpoint map for a generator profile") {
    tree.replace("cells/demo.yaml", "../lamps/sine-generator.yaml", "../lamps/thyristor-setpoint.yaml");
    const ConfigError e = error_of([&] { load_cell(tree.file("cells/demo.yaml")); });
    CHECK(e.key() == "devices.lamps.register_map");
    CHECK(e.problem() == "'thyristor-setpoint' is a setpoint register map, but profile is generator");
  }
}

// ---- check(): the key tables' ranges and rules on structs built in code ----

TEST_CASE("Config check: a struct built in code is held to its key table, every problem named", "[config][check]") {
  LampsConfig lamps;
  lamps.endpoint = {"127.0.0.1", 1502};
  CHECK_NOTHROW(lamps.check());  // the defaults are in range

  lamps.response_timeout_ms = 5;
  lamps.setpoint_rate_hz = std::nan("");
  lamps.endpoint.host = "lamps.local";
  try {
    lamps.check();
    FAIL("an out-of-range lamps configuration passed");
  } catch (const thermocell::Error& e) {
    const std::string what = e.what();
    CHECK_THAT(what, Catch::StartsWith("devices.lamps: "));
    CHECK_THAT(what, Catch::Contains("response_timeout_ms: 5 is outside [10, 10000]"));
    CHECK_THAT(what, Catch::Contains("setpoint_rate_hz: nan is outside"));
    CHECK_THAT(what, Catch::Contains("host: 'lamps.local' is not an IP address"));
  }

  // A rule between keys, as the reader reports it.
  LampsConfig slow;
  slow.endpoint = {"127.0.0.1", 1502};
  slow.response_timeout_ms = 2000;
  slow.watchdog_ms = 1000;
  CHECK_THROWS_WITH(slow.check(), Catch::Contains("must be longer than response_timeout_ms"));

  PlcConfig plc;
  plc.listen = {"127.0.0.1", 1502};
  CHECK_THROWS_WITH(plc.check(), Catch::Contains("allowed_clients: expected at least one client address"));
  plc.allowed_clients = {"127.0.0.1", "plc"};
  CHECK_THROWS_WITH(plc.check(), Catch::Contains("'plc' is not an IP address"));
  plc.allowed_clients = {"127.0.0.1"};
  CHECK_NOTHROW(plc.check());
}

TEST_CASE("Config check: a loaded cell passes, and a change made in code afterwards is named at its dotted key", "[config][check]") {
  CellConfig cell = load_cell(thermocell::test::source_dir() / "config/cells/demo.yaml");
  CHECK_NOTHROW(cell.check());

  cell.projectors.at(0).timeout_ms = 1;
  CHECK_THROWS_WITH(cell.check(), Catch::Contains("devices.projectors[0].timeout_ms: 1 is outside"));
  cell.projectors.at(0).timeout_ms = 2000;

  // The plans and the scene, read from files of their own, are checked with the cell.
  REQUIRE_FALSE(cell.plans.empty());
  cell.plans.at(0).plan.lockin.at(0).measurement_periods = 0;
  CHECK_THROWS_WITH(cell.check(), Catch::Contains("lockin[0].measurement_periods: 0 is outside [1, 100]"));
}

TEST_CASE("A plan's POD study: read with the plan, saved relative to it, a bad one refused naming the member",
          "[config][pod]") {
  thermocell::test::TempDir dir;
  const std::string study = R"({"format": "thermocell-pod-v1",
    "study": {"date": "2026-12-25T10:00:00Z", "seed": 7, "inserts_per_kind": 100, "scene": "scenes/demo.yaml"},
    "false_calls": {"count": 1, "sound_area_m2": 12.5, "per_m2": 0.08},
    "bands": [{"kind": "air_gap", "depth_mm": [0.5, 1.0], "plots": ["plots/a.png"],
               "hit_miss": {"n": 140, "a90_mm": 4.1, "a90_95_mm": 4.6}, "ahat_vs_a": {"a90_95_mm": 4.9}},
              {"kind": "air_gap", "depth_mm": [3.0, 3.5],
               "hit_miss": {"n": 138, "a90_mm": null, "a90_95_mm": null, "problem": "every flaw was missed"},
               "ahat_vs_a": {"a90_95_mm": null}}]})";
  dir.write("pod/pod.json", study);
  std::string text = demo_plan_text();
  text += "pod: pod/pod.json\n";
  const fs::path file = dir.write("plan.yaml", text);
  const PlanConfig plan = load_plan(file);
  REQUIRE(plan.pod);
  CHECK(plan.pod->seed == 7);
  CHECK(plan.pod->false_calls_per_m2 == 0.08);
  REQUIRE(plan.pod->bands.size() == 2);
  const auto* band = plan.pod->band("air_gap", 0.7);
  REQUIRE(band != nullptr);
  CHECK(*band->a90_95_mm == 4.6);
  CHECK(*band->ahat_a90_95_mm == 4.9);
  CHECK(band->plots.at(0) == dir.path() / "pod/plots/a.png");
  CHECK_FALSE(plan.pod->band("air_gap", 3.2)->a90_95_mm);
  CHECK(plan.pod->band("air_gap", 3.2)->problem == "every flaw was missed");
  CHECK(plan.pod->band("ptfe_film", 0.7) == nullptr);
  fs::create_directories(dir.path() / "saved");
  save_plan(dir.path() / "saved/plan.yaml", plan, "");
  CHECK_THAT(read_text(dir.path() / "saved/plan.yaml"), Catch::Contains("pod: ../pod/pod.json"));
  CHECK(load_plan(dir.path() / "saved/plan.yaml").pod->bands.size() == 2);

  std::string broken = study;
  broken.replace(broken.find("\"n\": 140"), 8, "\"n\": \"many\"");
  dir.write("pod/pod.json", broken);
  try {
    load_plan(file);
    FAIL("a bad POD study was accepted");
  } catch (const ConfigError& e) {
    CHECK_THAT(std::string(e.what()), Catch::Contains("plan.yaml:") && Catch::Contains("pod") &&
                                          Catch::Contains("pod.json: bands[0].hit_miss.n: not a number"));
  }
  std::string negative = study;
  negative.replace(negative.find("\"seed\": 7"), 9, "\"seed\": -7");
  dir.write("pod/pod.json", negative);
  CHECK_THROWS_WITH(load_plan(file), Catch::Contains("study.seed: not a whole number"));
  dir.write("pod/pod.json", "{\"format\": \"thermocell-plan-v1\"}");
  CHECK_THROWS_WITH(load_plan(file), Catch::Contains("not a POD study"));
}

TEST_CASE("A reference standard's certificate: the shipped one loads, a bad one is refused naming line and key", "[config][standard]") {
  const StandardCertificate c = load_standard(thermocell::test::source_dir() / "config/standards/demo-block.yaml");
  CHECK(c.id == "TC-RS-0001");
  CHECK(c.expiry == "2027-11-30");
  REQUIRE(c.inserts.size() == 6);
  CHECK(c.inserts[5].kind == PlantedDefect::Kind::ReleaseFilm);
  CHECK(c.tolerances.depth_bound_mm(2.0) == 0.5);
  CHECK(c.tolerances.depth_bound_mm(0.4) == 0.3);

  thermocell::test::TempDir dir;
  const std::string good = read_text(thermocell::test::source_dir() / "config/standards/demo-block.yaml");
  const auto refused = [&](const std::string& from, const std::string& to) {
    std::string text = good;
    REQUIRE(text.find(from) != std::string::npos);
    text.replace(text.find(from), from.size(), to);
    try {
      load_standard(dir.write("block.yaml", text));
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  CHECK_THAT(refused("expiry: 2027-11-30", "expiry: 2026-11-30"), Catch::Contains("block.yaml:") && Catch::Contains("expiry") &&
                                                                     Catch::Contains("before the certificate's date"));
  CHECK_THAT(refused("date: 2026-12-01", "date: 2026-02-30"), Catch::Contains("'2026-02-30' is not a date"));
  CHECK_THAT(refused("depth_mm: 1.2,", "depth_mm: 4.2,"), Catch::Contains("inserts[5].depth_mm") && Catch::Contains("less than the material thickness"));
  CHECK_THAT(refused("{id: RS2,", "{id: RS1,"), Catch::Contains("insert id 'RS1' appears twice"));
  CHECK_THAT(refused("id: TC-RS-0001\n", ""), Catch::Contains("id") && Catch::Contains("required"));
}
