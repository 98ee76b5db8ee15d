// tools/bench texture: the seed thesis' largest case (4 m diameter, 2 m wide
// fuselage panel, 1.64 million vertices, 105 fields at 1.0-1.2 m), the 30-field
// demo panel, and the z-buffer's occlusion decisions against exact ray casting
// on a skin with stringers.
#include <sys/resource.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <random>
#include <thread>

#include "reconstruction/pipeline/field_io.hpp"
#include "reconstruction/mesh/mesh_io.hpp"
#include "reconstruction/model/model_export.hpp"
#include "reconstruction/camera/projection.hpp"
#include "reconstruction/model/texture.hpp"
#include "tests/support/synthetic.hpp"
#include "tools/benchmarks/bench_output.hpp"

namespace thermocell::bench {
namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

double peak_memory_mb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;
}

// A sound part: the same phase everywhere plus sensor noise, so the stitched
// model has no seams and must show no defect. Texturing time does not depend on
// the image content.
LayerImages sound_part_images(const CameraIntrinsics& camera, double frequency, std::mt19937_64& rng) {
  LayerImages images{frequency, cv::Mat(camera.height_px, camera.width_px, CV_32FC1),
                     cv::Mat(camera.height_px, camera.width_px, CV_32FC1)};
  std::normal_distribution<float> noise(0, 0.003f);
  for (int v = 0; v < camera.height_px; ++v) {
    for (int u = 0; u < camera.width_px; ++u) {
      images.amplitude.at<float>(v, u) = 10 + 10 * noise(rng);
      images.phase.at<float>(v, u) = -0.5f + noise(rng);
    }
  }
  return images;
}

// Fields in a grid over a cylinder sector: `along` x `across`, standoff in [lo, hi].
std::vector<FieldData> grid_fields(double arc_mm, double width_mm, int along, int across, double standoff_lo,
                                   double standoff_hi, std::mt19937_64& rng) {
  const CameraIntrinsics camera = test::thesis_camera();
  const LayerImages images = sound_part_images(camera, 0.1, rng);
  std::uniform_real_distribution<double> standoff(standoff_lo, standoff_hi);
  std::vector<FieldData> fields;
  for (int j = 0; j < across; ++j) {
    for (int i = 0; i < along; ++i) {
      const double s = -arc_mm / 2 + arc_mm * (i + 0.5) / along;
      const double y = -width_mm / 2 + width_mm * (j + 0.5) / across;
      FieldData f;
      f.field_id = static_cast<int>(fields.size()) + 1;
      f.camera = {camera, test::field_camera(s, y, 1.0, rng, standoff(rng))};
      f.layers.push_back(images);
      fields.push_back(f);
    }
  }
  return fields;
}

// The layers' values and sources of two builds: vertices that differ.
std::size_t differing_vertices(const TexturedModel& a, const TexturedModel& b) {
  std::size_t differ = 0;
  for (std::size_t v = 0; v < a.source_field().size(); ++v) {
    bool same = a.source_field()[v] == b.source_field()[v];
    for (std::size_t l = 0; l < a.layers().size(); ++l) {
      const float pa = a.layers()[l].phase[v], pb = b.layers()[l].phase[v];
      same = same && (pa == pb || (std::isnan(pa) && std::isnan(pb)));
    }
    differ += same ? 0 : 1;
  }
  return differ;
}

void model_case(const std::string& name, const Mesh& mesh, const std::vector<FieldData>& fields) {
  auto start = Clock::now();
  const MeshIndex index(mesh);
  const double index_s = seconds_since(start);
  const int threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  TexturedModel one_thread(mesh, {0.1}, StitchPolicy::BestView);
  start = Clock::now();
  texture_fields(mesh, index, fields, one_thread, 1);
  const double one_thread_s = seconds_since(start);
  TexturedModel model(mesh, {0.1}, StitchPolicy::BestView);
  std::vector<double> seconds_per_field;
  const auto all = Clock::now();
  texture_fields(mesh, index, fields, model, threads, &seconds_per_field);
  std::vector<double> per_field_ms;
  for (double s : seconds_per_field) per_field_ms.push_back(1e3 * s);
  model.finish();
  const double fields_s = seconds_since(all);
  start = Clock::now();
  const auto layers = build_tomography(mesh, model, 0.4);
  const auto areas = vertex_areas(mesh);
  const auto defects = detect_defects(mesh, vertex_adjacency(mesh), areas, model, layers, {});
  const double analysis_s = seconds_since(start);
  const Coverage coverage = model.coverage(areas);
  emit("texture", name, "vertices", static_cast<double>(mesh.vertex_count()), "vertices");
  emit("texture", name, "fields", static_cast<double>(fields.size()), "fields");
  emit("texture", name, "index_build_s", index_s, "s");
  emit("texture", name, "per_field_ms_median", percentile(per_field_ms, 50), "ms");
  emit("texture", name, "per_field_ms_max", percentile(per_field_ms, 100), "ms");
  const auto slowest = std::max_element(per_field_ms.begin(), per_field_ms.end()) - per_field_ms.begin();
  emit("texture", name, "slowest_field_index", static_cast<double>(slowest), "index");
  emit("texture", name, "threads", threads, "threads");
  emit("texture", name, "model_total_s", index_s + fields_s, "s");
  emit("texture", name, "model_total_s_one_thread", index_s + one_thread_s, "s");
  emit("texture", name, "ratio_fields_s_one_thread_vs_threads", one_thread_s / fields_s, "ratio");
  emit("texture", name, "vertices_differing_from_one_thread", static_cast<double>(differing_vertices(one_thread, model)),
       "vertices");
  emit("texture", name, "tomography_and_defects_s", analysis_s, "s");
  emit("texture", name, "seen_fraction", coverage.seen_fraction(), "fraction");
  emit("texture", name, "defects_on_featureless_part", static_cast<double>(defects.size()), "defects");
  emit("texture", name, "peak_memory_mb", peak_memory_mb(), "MB");
}

void fuselage() {
  // 4 m diameter, 2 m wide: half the circumference (6283 mm) by 2000 mm at 2.77 mm
  // spacing gives 2269 x 723 = 1 640 487 vertices (the thesis: 1 640 555).
  auto start = Clock::now();
  const Mesh generated = make_cylinder_sector(2000, M_PI * 2000, 2000, 2.77);
  const double generate_s = seconds_since(start);
  const auto file = std::filesystem::temp_directory_path() / ("thermocell-bench-fuselage-" + std::to_string(::getpid()) + ".ply");
  write_ply(file, generated, generated.vertices, {}, {}, {});
  start = Clock::now();
  const LoadedMesh loaded = load_mesh(file);
  const double load_s = seconds_since(start);
  std::filesystem::remove(file);
  emit("texture", "fuselage 105 fields", "mesh_generate_s", generate_s, "s");
  emit("texture", "fuselage 105 fields", "mesh_load_ply_s", load_s, "s");
  std::mt19937_64 rng(105);
  const auto fields = grid_fields(M_PI * 2000 * 0.9, 2000, 15, 7, 1000, 1200, rng);
  model_case("fuselage 105 fields", loaded.mesh, fields);
}

void demo_panel() {
  const Mesh mesh = make_cylinder_sector(2000, 1000, 500, 2);
  std::mt19937_64 rng(30);
  model_case("demo panel 30 fields", mesh, grid_fields(1000, 500, 6, 5, 550, 550, rng));
}

// Skin with radial blade stringers every 100 mm of arc, 30 mm high, seen obliquely.
void occlusion() {
  constexpr double kRadius = 2000, kArc = 800, kWidth = 400, kHeight = 30;
  Mesh mesh = make_cylinder_sector(kRadius, kArc, kWidth, 2);
  const std::size_t skin = mesh.vertex_count();
  std::vector<double> blades;
  for (double s = -350; s <= 350; s += 100) blades.push_back(s / kRadius);
  for (double theta : blades) {
    Mesh blade = make_flat_plate(kHeight, kWidth, 2);  // x -> radial offset, y -> y
    const Eigen::Vector3f radial(static_cast<float>(std::sin(theta)), 0, static_cast<float>(std::cos(theta)));
    for (auto& v : blade.vertices) {
      const float r = static_cast<float>(kRadius) + v.x() + static_cast<float>(kHeight / 2);
      v = Eigen::Vector3f(0, v.y(), static_cast<float>(-kRadius)) + r * radial;
    }
    compute_normals(blade);
    const auto base = static_cast<std::uint32_t>(mesh.vertices.size());
    mesh.vertices.insert(mesh.vertices.end(), blade.vertices.begin(), blade.vertices.end());
    mesh.normals.insert(mesh.normals.end(), blade.normals.begin(), blade.normals.end());
    for (auto t : blade.triangles) mesh.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
  }
  const MeshIndex index(mesh);
  FieldProjector projector(mesh, index);
  const CameraIntrinsics camera = test::thesis_camera();
  std::size_t in_view = 0, agree = 0, wrongly_visible = 0, wrongly_hidden = 0, hidden_total = 0;
  std::mt19937_64 rng(9);
  for (int f = 0; f < 8; ++f) {
    // Cameras 700 mm from the surface, looking at it 30 deg off its normal, across the stringers.
    const double s0 = -250 + 500.0 * f / 7, y0 = (f % 2 ? 60 : -60);
    const double tilt = (f % 2 ? 1 : -1) * 30 * M_PI / 180;
    const Eigen::Vector3d target = test::cylinder_point(s0, y0);
    const double theta = s0 / kRadius;
    const Eigen::Vector3d normal(std::sin(theta), 0, std::cos(theta)), along(std::cos(theta), 0, -std::sin(theta));
    const Eigen::Vector3d centre = target + 700 * (std::cos(tilt) * normal + std::sin(tilt) * along);
    const Eigen::Vector3d forward = (target - centre).normalized();
    const Eigen::Vector3d right = Eigen::Vector3d::UnitY().cross(forward).normalized();
    Eigen::Matrix3d part_r_cam;
    part_r_cam << right, forward.cross(right), forward;
    const ViewCamera view{camera, Rigid3d(part_r_cam, centre).inverse()};
    std::vector<char> seen(mesh.vertex_count(), 0);
    for (const auto& s : projector.visible_vertices(view)) seen[s.vertex] = 1;
    for (std::size_t v = 0; v < skin; ++v) {
      const Eigen::Vector3d p = mesh.vertices[v].cast<double>();
      const Eigen::Vector3d x = view.cam_from_part * p;
      if (x.z() <= 0) continue;
      const Eigen::Vector2d uv = project(camera, x);
      if (uv.x() < 1 || uv.y() < 1 || uv.x() > camera.width_px - 2 || uv.y() > camera.height_px - 2) continue;
      // Far off axis the thesis lens polynomial folds back into the image; such a
      // point is not in view, and undistorting its pixel does not lead back to it.
      const auto ray = undistort_pixel(camera, uv);
      if (!ray || (*ray - x.head<2>() / x.z()).norm() > 1e-6) continue;
      if (mesh.normals[v].cast<double>().dot(centre - p) <= 0.05 * (centre - p).norm()) continue;
      ++in_view;
      // Exact: the segment from the camera centre to p against every blade rectangle.
      bool occluded = false;
      for (double b : blades) {
        const Eigen::Vector3d tangent(std::cos(b), 0, -std::sin(b)), radial(std::sin(b), 0, std::cos(b));
        const Eigen::Vector3d axis(0, 0, -kRadius);
        const double denominator = tangent.dot(p - centre);
        if (std::abs(denominator) < 1e-12) continue;
        const double s = tangent.dot(axis - centre) / denominator;
        if (s <= 0 || s >= 1 - 1e-6) continue;
        const Eigen::Vector3d hit = centre + s * (p - centre);
        const double r = (hit - axis).dot(radial);
        if (r >= kRadius && r <= kRadius + kHeight && std::abs(hit.y()) <= kWidth / 2) {
          occluded = true;
          break;
        }
      }
      hidden_total += occluded;
      if (seen[v] == !occluded) ++agree;
      if (seen[v] && occluded) ++wrongly_visible;
      if (!seen[v] && !occluded) ++wrongly_hidden;
    }
  }
  const std::string c = "skin with 30 mm stringers, 8 fields 30 deg oblique";
  const double n = static_cast<double>(in_view);
  emit("texture", c, "vertices_checked", n, "vertex-views");
  emit("texture", c, "occluded_fraction", static_cast<double>(hidden_total) / n, "fraction");
  emit("texture", c, "agreement_with_ray_casting_pct", 100 * static_cast<double>(agree) / n, "%");
  emit("texture", c, "wrongly_visible_pct", 100 * static_cast<double>(wrongly_visible) / n, "%");
  emit("texture", c, "wrongly_hidden_pct", 100 * static_cast<double>(wrongly_hidden) / n, "%");
}

}  // namespace

int run_texture_bench(int /*trials*/) {
  occlusion();
  demo_panel();
  fuselage();
  return 0;
}

}  // namespace thermocell::bench
