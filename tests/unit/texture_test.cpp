#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>
#include <fstream>
#include <random>

#include "reconstruction/mesh/mesh.hpp"
#include "reconstruction/mesh/mesh_io.hpp"
#include "reconstruction/model/outline.hpp"
#include "reconstruction/model/model_export.hpp"
#include "reconstruction/camera/projection.hpp"
#include "reconstruction/model/texture.hpp"
#include "reconstruction/model/thermal.hpp"
#include "tests/support/field_render.hpp"
#include "tests/support/synthetic.hpp"
#include "tests/support/run_command.hpp"
#include "tests/support/temp_dir.hpp"

using namespace thermocell;

namespace {

FieldData field_of(int id, const Rigid3d& cam_from_part, const test::SurfaceHit& hit,
                   const std::function<float(const Eigen::Vector3d&)>& amplitude,
                   const std::function<float(const Eigen::Vector3d&)>& phase, double frequency = 0.1) {
  FieldData f;
  f.field_id = id;
  f.camera = {test::thesis_camera(), cam_from_part};
  f.layers.push_back({frequency, test::render_field(f.camera.intrinsics, cam_from_part, hit, amplitude),
                      test::render_field(f.camera.intrinsics, cam_from_part, hit, phase)});
  return f;
}

// Appends `other` to `mesh`.
void append(Mesh& mesh, const Mesh& other) {
  const auto base = static_cast<std::uint32_t>(mesh.vertices.size());
  mesh.vertices.insert(mesh.vertices.end(), other.vertices.begin(), other.vertices.end());
  mesh.normals.insert(mesh.normals.end(), other.normals.begin(), other.normals.end());
  for (auto t : other.triangles) mesh.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
}

}  // namespace

TEST_CASE("A known pattern comes back at the vertices it was painted on", "[texture]") {
  const Mesh plate = make_flat_plate(300, 200, 2);
  const MeshIndex index(plate);
  FieldProjector projector(plate, index);
  const Rigid3d camera = test::camera_above({10, -5, 0}, 550);
  const auto amplitude = [](const Eigen::Vector3d& p) { return static_cast<float>(5 + 0.01 * p.x() + 0.02 * p.y()); };
  const auto phase = [](const Eigen::Vector3d& p) { return static_cast<float>(0.004 * p.x() - 0.3); };
  const FieldData field = field_of(7, camera, test::hit_plate, amplitude, phase);
  const auto visible = projector.visible_vertices(field.camera);
  // The calibrated camera (fx 1972 px over 640 px) sees 178 x 143 mm at 550 mm:
  // about 90 x 72 vertices at 2 mm, a little more through the barrel distortion.
  CHECK(visible.size() > 6300);
  CHECK(visible.size() < 7200);
  TexturedModel model(plate, {0.1}, StitchPolicy::BestView);
  model.add_field(field, visible);
  model.finish();
  double worst = 0;
  for (const auto& s : visible) {
    const Eigen::Vector3d p = plate.vertices[s.vertex].cast<double>();
    worst = std::max(worst, static_cast<double>(std::abs(model.layers()[0].amplitude[s.vertex] - amplitude(p))));
    worst = std::max(worst, static_cast<double>(std::abs(model.layers()[0].phase[s.vertex] - phase(p))));
    CHECK(model.source_field()[s.vertex] == 7);
  }
  // Bilinear sampling of a linear pattern is exact up to float rounding.
  CHECK(worst < 2e-3);
}

TEST_CASE("A stringer hides the skin behind it, as exact ray casting says", "[texture][occlusion]") {
  Mesh part = make_flat_plate(300, 300, 2);
  // A 40 mm high wall along y at x = 0, spanning y in [-60, 60].
  Mesh wall = make_flat_plate(40, 120, 2);  // x in [-20, 20] -> z, y -> y
  for (auto& v : wall.vertices) v = Eigen::Vector3f(0, v.y(), v.x() + 20);
  compute_normals(wall);
  for (auto& n : wall.normals) n = -n;  // facing +x, towards the camera below
  const std::size_t plate_vertices = part.vertex_count();
  append(part, wall);
  const MeshIndex index(part);
  FieldProjector projector(part, index);
  // Oblique view from +x: the wall shadows the skin at x < 0.
  const Eigen::Vector3d centre(350, 0, 400);
  const Eigen::Vector3d forward = (Eigen::Vector3d(-30, 0, 0) - centre).normalized();
  const Eigen::Vector3d right = Eigen::Vector3d::UnitY().cross(forward).normalized();
  Eigen::Matrix3d part_r_cam;
  part_r_cam << right, forward.cross(right), forward;
  const ViewCamera camera{test::thesis_camera(), Rigid3d(part_r_cam, centre).inverse()};
  const auto visible = projector.visible_vertices(camera);
  std::vector<char> seen(part.vertex_count(), 0);
  for (const auto& s : visible) seen[s.vertex] = 1;
  int in_view = 0, agree = 0, wrongly_visible = 0, hidden = 0;
  for (std::size_t v = 0; v < plate_vertices; ++v) {
    const Eigen::Vector3d p = part.vertices[v].cast<double>();
    const Eigen::Vector3d x = camera.cam_from_part * p;
    const Eigen::Vector2d uv = project(camera.intrinsics, x);
    if (uv.x() < 2 || uv.y() < 2 || uv.x() > 637 || uv.y() > 509) continue;
    ++in_view;
    // Exact: does the segment from the camera to p cross the wall?
    bool occluded = false;
    if (p.x() < 0) {
      const double s = centre.x() / (centre.x() - p.x());
      const Eigen::Vector3d crossing = centre + s * (p - centre);
      occluded = crossing.z() >= 0 && crossing.z() <= 40 && std::abs(crossing.y()) <= 60;
    }
    hidden += occluded;
    if (seen[v] == !occluded) ++agree;
    if (seen[v] && occluded) ++wrongly_visible;
  }
  CHECK(hidden > 500);  // the case really has an occluded region
  CHECK(agree >= 0.985 * in_view);
  CHECK(wrongly_visible <= 0.005 * in_view);
}

TEST_CASE("Stitching: the best view wins in the overlap, first-wins keeps the first, feathering blends", "[texture]") {
  const Mesh plate = make_flat_plate(300, 200, 2);
  const MeshIndex index(plate);
  FieldProjector projector(plate, index);
  const auto constant = [](float c) { return [c](const Eigen::Vector3d&) { return c; }; };
  const FieldData left = field_of(1, test::camera_above({-40, 0, 0}, 550), test::hit_plate, constant(1), constant(0.1f));
  const FieldData right = field_of(2, test::camera_above({40, 0, 0}, 550), test::hit_plate, constant(2), constant(0.2f));
  const auto left_visible = projector.visible_vertices(left.camera);
  const auto right_visible = projector.visible_vertices(right.camera);
  const auto vertex_at = [&](float x, float y) {
    std::uint32_t best = 0;
    for (std::uint32_t v = 0; v < plate.vertex_count(); ++v) {
      if ((plate.vertices[v] - Eigen::Vector3f(x, y, 0)).norm() < (plate.vertices[best] - Eigen::Vector3f(x, y, 0)).norm()) best = v;
    }
    return best;
  };
  const auto near_left = vertex_at(-20, 0), near_right = vertex_at(20, 0);
  for (StitchPolicy policy : {StitchPolicy::BestView, StitchPolicy::FirstWins, StitchPolicy::Feathered}) {
    TexturedModel model(plate, {0.1}, policy);
    model.add_field(left, left_visible);
    model.add_field(right, right_visible);
    model.finish();
    INFO(to_string(policy));
    CHECK(model.fields_seen()[near_left] == 2);
    const float a_left = model.layers()[0].amplitude[near_left];
    const float a_right = model.layers()[0].amplitude[near_right];
    switch (policy) {
      case StitchPolicy::BestView:
        CHECK(a_left == Approx(1));
        CHECK(a_right == Approx(2));
        CHECK(model.source_field()[near_right] == 2);
        break;
      case StitchPolicy::FirstWins:
        CHECK(a_left == Approx(1));
        CHECK(a_right == Approx(1));
        break;
      case StitchPolicy::Feathered:
        CHECK(a_left > 1.0f);
        CHECK(a_left < 1.5f);
        CHECK(a_right > 1.5f);
        CHECK(a_right < 2.0f);
        CHECK(model.layers()[0].phase[near_left] > 0.1f);
        break;
    }
  }
}

TEST_CASE("Coverage shows the gap between two fields", "[texture]") {
  const Mesh plate = make_flat_plate(300, 100, 2);
  const MeshIndex index(plate);
  FieldProjector projector(plate, index);
  TexturedModel model(plate, {0.1}, StitchPolicy::BestView);
  const auto one = [](const Eigen::Vector3d&) { return 1.0f; };
  // 300 mm standoff: footprints of 106 mm, centred 200 mm apart leave x in (-47, 47) unseen.
  for (const auto& [id, x] : {std::pair{1, -100.0}, std::pair{2, 100.0}}) {
    const FieldData f = field_of(id, test::camera_above({x, 0, 0}, 300), test::hit_plate, one, one);
    model.add_field(f, projector.visible_vertices(f.camera));
  }
  const Coverage c = model.coverage(vertex_areas(plate));
  CHECK(c.unseen_vertices > 0);
  CHECK(c.seen_fraction() < 0.75);
  for (std::uint32_t v = 0; v < plate.vertex_count(); ++v) {
    const float x = plate.vertices[v].x();
    if (std::abs(x) < 40) CHECK(model.fields_seen()[v] == 0);
    if (std::abs(std::abs(x) - 100) < 30 && std::abs(plate.vertices[v].y()) < 30) CHECK(model.fields_seen()[v] == 1);
  }
}

TEST_CASE("Tomography layers sit at the diffusion length below a curved shell", "[texture][tomography]") {
  const Mesh cylinder = make_cylinder_sector(2000, 400, 200, 4);
  TexturedModel model(cylinder, {0.4, 0.1, 0.05}, StitchPolicy::BestView);
  const auto layers = build_tomography(cylinder, model, 0.4);
  REQUIRE(layers.size() == 3);
  CHECK(layers[0].frequency_hz == 0.4);  // shallowest first
  for (const auto& layer : layers) {
    const double mu = thermal_diffusion_length_mm(0.4, layer.frequency_hz);
    CHECK(layer.depth_mm == Approx(mu));
    for (std::size_t v = 0; v < cylinder.vertex_count(); v += 37) {
      const Eigen::Vector3f& p = layer.positions[v];
      // The offset surface of a cylinder is the cylinder of radius R - mu.
      CHECK(std::hypot(p.x(), p.z() + 2000) == Approx(2000 - mu).epsilon(0.01 * mu / 2000));
      CHECK((p - cylinder.vertices[v]).norm() == Approx(mu).epsilon(0.01));
    }
  }
}

namespace {

// The cylinder sector of the defect tests, with what the detector needs of it; not
// to be copied (the projector refers to the mesh and its index).
struct DefectCylinder {
  Mesh mesh = make_cylinder_sector(2000, 220, 180, 1.5);
  MeshIndex index{mesh};
  FieldProjector projector{mesh, index};
  VertexAdjacency adjacency = vertex_adjacency(mesh);
  std::vector<float> areas = vertex_areas(mesh);
};

// A disc of phase contrast planted on it.
struct Planted {
  Eigen::Vector3d centre;
  double radius;
  float contrast;
};

}  // namespace

TEST_CASE("Planted defects are found where they are, a sound part yields none", "[texture][defects]") {
  DefectCylinder c;
  const Mesh& cylinder = c.mesh;
  FieldProjector& projector = c.projector;
  const VertexAdjacency& adjacency = c.adjacency;
  const std::vector<float>& areas = c.areas;
  const std::vector<Planted> planted = {{test::cylinder_point(-40, -30), 8, -0.08f},
                                        {test::cylinder_point(35, 25), 5, -0.05f},
                                        {test::cylinder_point(10, -40), 10, 0.06f}};
  std::mt19937_64 rng(8);
  std::normal_distribution<float> noise(0, 0.004f);
  const auto phase_of = [&](bool with_defects) {
    return [&, with_defects](const Eigen::Vector3d& p) {
      // A gentle lamp-pattern gradient plus noise, and the defects' contrast.
      float value = static_cast<float>(-0.6 + 0.0005 * p.x() + 0.0003 * p.y()) + noise(rng);
      if (with_defects) {
        for (const auto& d : planted) {
          if ((p - d.centre).norm() < d.radius) value += d.contrast;
        }
      }
      return value;
    };
  };
  const auto amplitude = [](const Eigen::Vector3d&) { return 10.0f; };
  for (const bool with_defects : {true, false}) {
    std::mt19937_64 camera_rng(2);
    const Rigid3d camera = test::field_camera(0, 0, 0.0, camera_rng);
    const FieldData field = field_of(3, camera, test::hit_cylinder(2000), amplitude, phase_of(with_defects));
    TexturedModel model(cylinder, {0.1}, StitchPolicy::BestView);
    model.add_field(field, projector.visible_vertices(field.camera));
    const auto layers = build_tomography(cylinder, model, 0.4);
    const auto defects = detect_defects(cylinder, adjacency, areas, model, layers, {});
    if (!with_defects) {
      CHECK(defects.empty());
      continue;
    }
    REQUIRE(defects.size() == planted.size());
    for (const auto& d : planted) {
      const auto match = std::min_element(defects.begin(), defects.end(), [&](const Defect& a, const Defect& b) {
        return (a.centroid_in_part - d.centre).norm() < (b.centroid_in_part - d.centre).norm();
      });
      CHECK((match->centroid_in_part - d.centre).norm() < 1.0);
      CHECK(match->equivalent_diameter_mm == Approx(2 * d.radius).epsilon(0.15));
      CHECK(match->contrast_rad == Approx(d.contrast).epsilon(0.3));
      CHECK(match->fields == std::vector<int>{3});
    }
  }
}

TEST_CASE("A defect's outline is its edge, where the contrast falls to half, simplified within 0.2 mm", "[texture][defects]") {
  DefectCylinder c;
  const Mesh& cylinder = c.mesh;
  FieldProjector& projector = c.projector;
  // Discs whose edge is smooth, as a thermal wave's is (2 mm from 84 % to 16 %), one
  // of them stronger, and the same noise as above.
  const std::vector<Planted> planted = {{test::cylinder_point(-40, -30), 9, -0.08f}, {test::cylinder_point(35, 25), 6, 0.05f}};
  std::mt19937_64 rng(11);
  std::normal_distribution<float> noise(0, 0.004f);
  const auto phase = [&](const Eigen::Vector3d& p) {
    float value = -0.6f + noise(rng);
    for (const auto& d : planted) {
      value += d.contrast * static_cast<float>(0.5 * std::erfc(((p - d.centre).norm() - d.radius) / (std::sqrt(2.0) * 1.0)));
    }
    return value;
  };
  std::mt19937_64 camera_rng(2);
  const FieldData field = field_of(3, test::field_camera(0, 0, 0.0, camera_rng), test::hit_cylinder(2000),
                                   [](const Eigen::Vector3d&) { return 10.0f; }, phase);
  TexturedModel model(cylinder, {0.1}, StitchPolicy::BestView);
  model.add_field(field, projector.visible_vertices(field.camera));
  const auto defects = detect_defects(cylinder, c.adjacency, c.areas, model, build_tomography(cylinder, model, 0.4), {});
  REQUIRE(defects.size() == planted.size());
  for (const auto& d : planted) {
    const auto match = std::min_element(defects.begin(), defects.end(), [&](const Defect& a, const Defect& b) {
      return (a.centroid_in_part - d.centre).norm() < (b.centroid_in_part - d.centre).norm();
    });
    const auto& outline = match->outline_in_part;
    INFO("radius " << d.radius << ", " << outline.size() << " points");
    // A closed loop round the disc, far fewer points than the contour's edge crossings.
    REQUIRE(outline.size() >= 8);
    CHECK(static_cast<double>(outline.size()) < 2 * M_PI * d.radius / 1.5);
    double worst = 0, turned = 0;
    for (std::size_t i = 0; i < outline.size(); ++i) {
      const Eigen::Vector3d& p = outline[i];
      worst = std::max(worst, std::abs((p - d.centre).norm() - d.radius));
      // The vertices and the middle of each segment: a chord of the circle sags.
      const Eigen::Vector3d mid = (p + outline[(i + 1) % outline.size()]) / 2;
      worst = std::max(worst, std::abs((mid - d.centre).norm() - d.radius));
      const Eigen::Vector3d a = p - d.centre, b = outline[(i + 1) % outline.size()] - d.centre;
      turned += std::atan2(a.cross(b).norm(), a.dot(b));
    }
    CHECK(worst < 0.5);
    CHECK(turned == Approx(2 * M_PI).margin(0.01));  // once round, no doubling back
  }
}

TEST_CASE("A closed polyline is simplified to within its tolerance, and no further", "[texture][defects]") {
  std::vector<Eigen::Vector3d> circle;
  for (int i = 0; i < 400; ++i) circle.emplace_back(10 * std::cos(2 * M_PI * i / 400), 10 * std::sin(2 * M_PI * i / 400), 0.01 * i);
  const auto simplified = simplify_closed_polyline(circle, 0.2);
  // A sagitta of 0.2 mm on a 10 mm circle: chords of 2 * sqrt(2 * 10 * 0.2) = 4 mm, some 16 of them.
  CHECK(simplified.size() >= 12);
  CHECK(simplified.size() <= 24);
  const auto distance_to_polyline = [&](const Eigen::Vector3d& p) {
    double best = 1e9;
    for (std::size_t i = 0; i < simplified.size(); ++i) {
      const Eigen::Vector3d a = simplified[i], b = simplified[(i + 1) % simplified.size()];
      const double t = std::clamp((p - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
      best = std::min(best, (p - (a + t * (b - a))).norm());
    }
    return best;
  };
  double worst = 0;
  for (const auto& p : circle) worst = std::max(worst, distance_to_polyline(p));
  CHECK(worst <= 0.2);
  CHECK(worst > 0.1);  // it did simplify as far as allowed
  const std::vector<Eigen::Vector3d> triangle = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  CHECK(simplify_closed_polyline(triangle, 0.2).size() == 3);
}

namespace {

// Runs `assimp info FILE` (Debian's assimp-utils, installed by tools/test) and
// returns its output, or "" when it fails to import the file.
std::string assimp_info(const std::filesystem::path& file) {
  const test::CommandRun r = test::run_command("assimp info '" + file.string() + "'");
  return r.exit_code == 0 ? r.out : "";
}

}  // namespace

TEST_CASE("The model exports open in an independent reader", "[texture][export]") {
  const Mesh plate = make_flat_plate(120, 80, 4);
  const MeshIndex index(plate);
  FieldProjector projector(plate, index);
  TexturedModel model(plate, {0.4, 0.1}, StitchPolicy::BestView);
  const auto ramp = [](const Eigen::Vector3d& p) { return static_cast<float>(0.01 * p.x()); };
  FieldData field = field_of(1, test::camera_above({0, 0, 0}, 550), test::hit_plate, ramp, ramp, 0.4);
  field.layers.push_back({0.1, field.layers[0].amplitude, field.layers[0].phase});
  model.add_field(field, projector.visible_vertices(field.camera));
  const auto layers = build_tomography(plate, model, 0.4);
  test::TempDir dir;
  const ModelFiles files = write_model(dir.path(), plate, model, layers);
  REQUIRE(files.layers.size() == 2);
  CHECK(files.layers[0].filename() == "layers_0.56mm.ply");
  CHECK(files.layers[1].filename() == "layers_1.13mm.ply");
  // Our own reader gets the scalars back...
  const LoadedMesh back = load_mesh(files.layers[1]);
  CHECK(back.mesh.vertex_count() == plate.vertex_count());
  CHECK(back.vertex_properties.count("phase_rad") == 1);
  CHECK(back.mesh.vertices[0].z() == Approx(-layers[1].depth_mm).epsilon(1e-5));
  // ...and assimp imports every file with the right counts.
  const std::string vertices = std::to_string(plate.vertex_count());
  const std::string faces = std::to_string(plate.triangles.size());
  for (const auto& file : {files.layers[0], files.coverage}) {
    const std::string info = assimp_info(file);
    INFO(file << "\n" << info);
    CHECK_THAT(info, Catch::Contains("Meshes:") && Catch::Contains(faces));
  }
  const std::string glb = assimp_info(files.glb);
  INFO(glb);
  CHECK_THAT(glb, Catch::Contains("Meshes:             2") || Catch::Contains("Meshes: 2"));
  CHECK_THAT(glb, Catch::Contains(faces));
  // Debian 12's assimp (5.2.5) has no VRML importer: check the VRML97 structure
  // ourselves: one Shape per layer, every triangle closed by -1, a colour per point.
  std::ifstream in(files.vrml);
  const std::string wrl((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  CHECK(wrl.rfind("#VRML V2.0 utf8\n", 0) == 0);
  std::size_t shapes = 0, closed = 0;
  for (auto at = wrl.find("Shape {"); at != std::string::npos; at = wrl.find("Shape {", at + 1)) ++shapes;
  for (auto at = wrl.find(", -1,"); at != std::string::npos; at = wrl.find(", -1,", at + 1)) ++closed;
  CHECK(shapes == 2);
  CHECK(closed == 2 * plate.triangles.size());
  CHECK_THAT(wrl, Catch::Contains("colorPerVertex TRUE"));
}

TEST_CASE("CAD overlays go into model.glb as a node of lines and points", "[texture][export]") {
  const Mesh plate = make_flat_plate(120, 80, 4);
  const MeshIndex index(plate);
  FieldProjector projector(plate, index);
  TexturedModel model(plate, {0.4}, StitchPolicy::BestView);
  const auto ramp = [](const Eigen::Vector3d& p) { return static_cast<float>(0.01 * p.x()); };
  const FieldData field = field_of(1, test::camera_above({0, 0, 0}, 550), test::hit_plate, ramp, ramp, 0.4);
  model.add_field(field, projector.visible_vertices(field.camera));
  Overlay overlay;
  overlay.file = "frames.json";
  overlay.name = "frames";
  overlay.polylines = {{"frame 1", {{-50, -30, 0}, {-50, 30, 0}, {-40, 30, 0}}}, {"frame 2", {{50, -30, 0}, {50, 30, 0}}}};
  overlay.points = {{"weld 1", {0, 10, 0}}};
  test::TempDir dir;
  const ModelFiles files = write_model(dir.path(), plate, model, build_tomography(plate, model, 0.4), {overlay});
  // Read back from the GLB itself: the JSON chunk, and the positions in the BIN chunk.
  std::ifstream in(files.glb, std::ios::binary);
  const std::string glb((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto u32 = [&](std::size_t at) {
    std::uint32_t v = 0;
    std::memcpy(&v, glb.data() + at, 4);
    return v;
  };
  REQUIRE(glb.size() > 20);
  const std::uint32_t json_length = u32(12);
  const nlohmann::json gltf = nlohmann::json::parse(glb.substr(20, json_length));
  const std::size_t bin = 20 + json_length + 8;
  const auto node = std::find_if(gltf["nodes"].begin(), gltf["nodes"].end(), [](const auto& n) { return n["name"] == "overlay: frames"; });
  REQUIRE(node != gltf["nodes"].end());
  CHECK((*node)["extras"]["points"] == nlohmann::json::array({"weld 1"}));
  const nlohmann::json& primitives = gltf["meshes"][(*node)["mesh"].get<std::size_t>()]["primitives"];
  REQUIRE(primitives.size() == 2);
  const auto positions = [&](const nlohmann::json& primitive) {
    const nlohmann::json& accessor = gltf["accessors"][primitive["attributes"]["POSITION"].get<std::size_t>()];
    const nlohmann::json& view = gltf["bufferViews"][accessor["bufferView"].get<std::size_t>()];
    std::vector<float> xyz(3 * accessor["count"].get<std::size_t>());
    std::memcpy(xyz.data(), glb.data() + bin + view["byteOffset"].get<std::size_t>(), xyz.size() * 4);
    std::vector<Eigen::Vector3f> out;
    for (std::size_t i = 0; i < xyz.size(); i += 3) out.emplace_back(xyz[i], xyz[i + 1], xyz[i + 2]);
    return out;
  };
  CHECK(primitives[0]["mode"] == 1);  // LINES: three segments, each end written
  const auto segments = positions(primitives[0]);
  REQUIRE(segments.size() == 6);
  CHECK(segments[1] == Eigen::Vector3f(-50, 30, 0));
  CHECK(segments[2] == Eigen::Vector3f(-50, 30, 0));
  CHECK(segments[5] == Eigen::Vector3f(50, 30, 0));
  CHECK(primitives[1]["mode"] == 0);  // POINTS
  const auto points = positions(primitives[1]);
  REQUIRE(points.size() == 1);
  CHECK(points[0] == Eigen::Vector3f(0, 10, 0));
  // And an independent reader imports the file with the overlay in it.
  const std::string info = assimp_info(files.glb);
  INFO(info);
  CHECK_THAT(info, Catch::Contains("Meshes:"));
  CHECK_THAT(info, Catch::Contains("Lines") || Catch::Contains("lines"));
}

TEST_CASE("Distance to the mesh boundary: zero on the rim, along the surface inside, none beyond the limit", "[texture]") {
  const Mesh plate = make_flat_plate(100, 60, 2);  // x in [-50, 50], y in [-30, 30]
  const VertexAdjacency adjacency = vertex_adjacency(plate);
  const std::vector<float> d = boundary_distance(plate, adjacency, 12);
  for (std::size_t v = 0; v < plate.vertices.size(); ++v) {
    const Eigen::Vector3f& p = plate.vertices[v];
    const float to_rim = std::min(50 - std::abs(p.x()), 30 - std::abs(p.y()));
    INFO("vertex at " << p.x() << ", " << p.y());
    if (to_rim < 1e-3f) {
      CHECK(d[v] == 0);
    } else if (to_rim <= 10) {
      // Along mesh edges: at least the straight distance, at most the diagonal detour.
      CHECK(d[v] >= to_rim - 1e-3f);
      CHECK(d[v] <= to_rim * 1.5f + 1e-3f);
    } else if (to_rim > 12 * 1.5f) {
      CHECK(std::isinf(d[v]));
    }
  }
}

TEST_CASE("Fields textured on several threads give the one-thread model exactly", "[texture]") {
  // Twelve overlapping fields over a plate, each with its own pattern: in the
  // overlaps the stitching policy decides by order (first wins, the feathered sums'
  // rounding), so any field taken out of turn shows.
  const Mesh plate = make_flat_plate(400, 200, 2);
  const MeshIndex index(plate);
  std::vector<FieldData> fields;
  for (int i = 0; i < 12; ++i) {
    const double x = -150 + 300.0 * (i % 6) / 5, y = i < 6 ? -40 : 40;
    const auto pattern = [i](const Eigen::Vector3d& p) { return static_cast<float>(0.1 * i + 0.001 * p.x() - 0.002 * p.y()); };
    fields.push_back(field_of(i + 1, test::camera_above({x, y, 0}, 450), test::hit_plate, pattern, pattern));
  }
  for (const StitchPolicy policy : {StitchPolicy::BestView, StitchPolicy::FirstWins, StitchPolicy::Feathered}) {
    INFO(to_string(policy));
    TexturedModel one(plate, {0.1}, policy), many(plate, {0.1}, policy);
    texture_fields(plate, index, fields, one, 1);
    std::vector<double> seconds;
    texture_fields(plate, index, fields, many, 3, &seconds);
    one.finish();
    many.finish();
    REQUIRE(seconds.size() == fields.size());
    CHECK(std::all_of(seconds.begin(), seconds.end(), [](double s) { return s > 0; }));
    std::size_t differ = 0, seen = 0;
    for (std::size_t v = 0; v < plate.vertex_count(); ++v) {
      seen += one.source_field()[v] >= 0 ? 1 : 0;
      const float a1 = one.layers()[0].amplitude[v], a2 = many.layers()[0].amplitude[v];
      const float p1 = one.layers()[0].phase[v], p2 = many.layers()[0].phase[v];
      const bool same = one.source_field()[v] == many.source_field()[v] && one.fields_seen()[v] == many.fields_seen()[v] &&
                        (a1 == a2 || (std::isnan(a1) && std::isnan(a2))) && (p1 == p2 || (std::isnan(p1) && std::isnan(p2)));
      differ += same ? 0 : 1;
    }
    CHECK(seen > plate.vertex_count() / 2);
    CHECK(differ == 0);
  }
}

TEST_CASE("Phase contrast removes a smooth background and keeps a defect, signed", "[texture][colour]") {
  const Mesh plate = make_flat_plate(400, 300, 2);
  // The lamps' slow non-uniformity (0.2 rad across the plate) and a 20 mm defect
  // lagging by 0.05 rad.
  std::vector<float> phase(plate.vertices.size());
  for (std::size_t v = 0; v < phase.size(); ++v) {
    const Eigen::Vector3f& p = plate.vertices[v];
    phase[v] = static_cast<float>(0.2 * p.x() / 400 + 0.1 * std::sin(p.y() / 100) - (p.head<2>().norm() < 10 ? 0.05 : 0));
  }
  phase[7] = NAN;  // unseen
  const std::vector<float> contrast = phase_contrast(plate, phase, 40);
  CHECK(std::isnan(contrast[7]));
  float at_defect = 0, worst_sound = 0;
  for (std::size_t v = 0; v < phase.size(); ++v) {
    const Eigen::Vector3f& p = plate.vertices[v];
    if (p.head<2>().norm() < 4) at_defect = std::min(at_defect, contrast[v]);
    // Away from the defect and the edges (where the background is one-sided).
    if (p.head<2>().norm() > 40 && std::abs(p.x()) < 170 && std::abs(p.y()) < 120 && std::isfinite(contrast[v])) {
      worst_sound = std::max(worst_sound, std::abs(contrast[v]));
    }
  }
  // The background is constant over cells of 20 mm: what the ramp climbs within
  // half a cell, and the sine's curvature over the 60 mm it spans, remain.
  CHECK(at_defect == Approx(-0.05).margin(0.015));
  CHECK(worst_sound < 0.02);  // of the 0.3 rad the background spans
}

TEST_CASE("The layer colour map is symmetric, set by the noise, and its legend is in degrees with the depth", "[texture][colour]") {
  const ColorMap map = contrast_colors(0.3);
  CHECK(map.min == Approx(-3.0));
  CHECK(map.max == Approx(3.0));
  CHECK(map.unit == "deg");
  // White at zero, blue below, red above, grey where unseen.
  CHECK(map(0.0f) == Rgb{247, 247, 247});
  CHECK(map(-3.0f) == Rgb{33, 102, 172});
  CHECK(map(3.0f) == Rgb{178, 24, 43});
  CHECK(map(NAN) == Rgb{128, 128, 128});
  CHECK(contrast_colors(0).max == Approx(0.05));  // a noiseless layer still has a range

  const Mesh plate = make_flat_plate(120, 80, 4);
  const MeshIndex index(plate);
  FieldProjector projector(plate, index);
  TexturedModel model(plate, {0.4}, StitchPolicy::BestView);
  std::mt19937 random(5);
  std::normal_distribution<float> noise(0, 0.01f);
  const auto noisy = [&](const Eigen::Vector3d&) { return noise(random); };
  const FieldData field = field_of(1, test::camera_above({0, 0, 0}, 550), test::hit_plate, noisy, noisy, 0.4);
  model.add_field(field, projector.visible_vertices(field.camera));
  test::TempDir dir;
  const ModelFiles files = write_model(dir.path(), plate, model, build_tomography(plate, model, 0.4));
  REQUIRE(files.legends.size() == 1);
  const LayerLegend& legend = files.legends[0];
  // 0.01 rad of noise per pixel is 0.57 deg, less once sampled between pixels; the range is 10 of it.
  CHECK(legend.noise_deg > 0.1);
  CHECK(legend.noise_deg < 0.7);
  CHECK(legend.range_deg == Approx(10 * legend.noise_deg));
  CHECK(legend.depth_mm == Approx(thermal_diffusion_length_mm(0.4, 0.4)));
  const LoadedMesh back = load_mesh(files.layers[0]);
  CHECK(back.vertex_properties.count("phase_contrast_deg") == 1);
  std::ifstream in(files.glb, std::ios::binary);
  const std::string glb((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  CHECK_THAT(glb, Catch::Contains("\"legend_unit\":\"deg\"") && Catch::Contains("\"depth_mm\":0.56") &&
                      Catch::Contains("\"colormap\":\"diverging blue-white-red\""));
}

TEST_CASE("The seam step finds an offset between two fields and none where there is none", "[texture][colour]") {
  const Mesh plate = make_flat_plate(200, 100, 2);
  std::vector<int> source(plate.vertices.size());
  for (std::size_t v = 0; v < source.size(); ++v) source[v] = plate.vertices[v].x() < 0 ? 1 : 2;
  std::mt19937 random(3);
  std::normal_distribution<float> noise(0, 1);
  std::vector<float> sound(plate.vertices.size()), offset(plate.vertices.size());
  for (std::size_t v = 0; v < sound.size(); ++v) {
    sound[v] = noise(random);
    offset[v] = sound[v] + (source[v] == 2 ? 3.0f : 0.0f);  // field 2 stitched 3 sigma high
  }
  const SeamStep even = seam_step(plate, source, sound);
  CHECK(even.border_edges > 50);
  CHECK(even.across_rad == Approx(even.within_rad).epsilon(0.25));
  const SeamStep seam = seam_step(plate, source, offset);
  CHECK(seam.within_rad == Approx(even.within_rad));
  CHECK(seam.across_rad > 2 * seam.within_rad);
}

TEST_CASE("Stuck and dead pixels are replaced by their neighbours, and nothing else is touched", "[texture][bad-pixels]") {
  // Two frequencies of a smooth field, its phase crossing +-pi on the right, a
  // narrow defect that halves the amplitude of one pixel and takes a fifth off its
  // neighbours, and 2 % noise. Three pixels are stuck (amplitude 0, a phase of noise
  // at every frequency), two of them side by side; one pixel is 0 at one frequency
  // only, which no stuck pixel is. Right of x = 52 the camera sees past the part:
  // amplitude of noise, with two pixels at 0 there that no vertex sees.
  FieldData field;
  std::mt19937 random(7);
  std::normal_distribution<float> noise(0, 0.02f);
  std::uniform_real_distribution<float> any_phase(-3.14159f, 3.14159f);
  for (const double f : {0.4, 0.1}) {
    LayerImages l{f, cv::Mat(48, 64, CV_32FC1), cv::Mat(48, 64, CV_32FC1)};
    for (int y = 0; y < 48; ++y) {
      for (int x = 0; x < 64; ++x) {
        const float dip = x == 20 && y == 20 ? 0.5f : std::abs(x - 20) <= 1 && std::abs(y - 20) <= 1 ? 0.8f : 1.0f;
        l.amplitude.at<float>(y, x) = x >= 52 ? 0.2f * (1 + 10 * std::abs(noise(random)))
                                              : (20.0f + 0.1f * static_cast<float>(x)) * dip * (1 + noise(random));
        float p = 2.4f + 0.02f * static_cast<float>(x) + noise(random);
        if (p > 3.14159f) p -= 6.28318f;
        l.phase.at<float>(y, x) = p;
      }
    }
    field.layers.push_back(l);
  }
  const std::vector<cv::Point> stuck{{10, 10}, {40, 30}, {41, 30}};
  for (LayerImages& l : field.layers) {
    for (const cv::Point& p : stuck) {
      l.amplitude.at<float>(p) = 0;
      l.phase.at<float>(p) = any_phase(random);
    }
  }
  field.layers[1].amplitude.at<float>(5, 50) = 0;
  for (LayerImages& l : field.layers) {
    for (const cv::Point& p : {cv::Point(58, 10), cv::Point(60, 40)}) l.amplitude.at<float>(p) = 0;
  }
  std::vector<LayerImages> before;
  for (const LayerImages& l : field.layers) before.push_back({l.frequency_hz, l.amplitude.clone(), l.phase.clone()});

  CHECK(repair_unmodulated_pixels(field) == 3);
  for (std::size_t k = 0; k < field.layers.size(); ++k) {
    const LayerImages& l = field.layers[k];
    for (const cv::Point& p : stuck) {
      INFO("layer " << k << ", pixel (" << p.x << ", " << p.y << ")");
      const float expected_amplitude = 20.0f + 0.1f * static_cast<float>(p.x);
      CHECK(std::abs(l.amplitude.at<float>(p) / expected_amplitude - 1) < 0.06);
      // Circular: near x = 40 the phase is 3.2 rad, wrapped to about -3.08.
      const double expected_phase = 2.4 + 0.02 * p.x;
      CHECK(std::abs(std::remainder(l.phase.at<float>(p) - expected_phase, 2 * M_PI)) < 0.06);
    }
    int changed = 0;
    for (int y = 0; y < 48; ++y) {
      for (int x = 0; x < 64; ++x) {
        if (l.amplitude.at<float>(y, x) != before[k].amplitude.at<float>(y, x) ||
            l.phase.at<float>(y, x) != before[k].phase.at<float>(y, x)) {
          ++changed;
        }
      }
    }
    CHECK(changed == 3);  // the defect's pixels, the pixel 0 at one frequency and the background stay as measured
  }
  // Images of different sizes cannot be compared pixel by pixel: left alone.
  field.layers[1].amplitude = cv::Mat(10, 10, CV_32FC1, cv::Scalar(0));
  field.layers[1].phase = cv::Mat(10, 10, CV_32FC1, cv::Scalar(0));
  CHECK(repair_unmodulated_pixels(field) == 0);
}
