// tools/bench plan: plan generation on the demo panel (30 hand-made fields in the
// thesis) and on the thesis' fuselage half barrel (1.64 million vertices, 105
// hand-made fields at 1.0-1.2 m): fields, coverage, reference point depth spread,
// and time; and the STEP demo part read and meshed (config/parts/fuselage-window.step
// at the default tessellation): vertices, mean edge, time.
#include <chrono>
#include <numbers>

#include <Eigen/Geometry>

#include "reconstruction/mesh/cad_import.hpp"
#include "reconstruction/plan/plan_generator.hpp"
#include "tests/support/synthetic.hpp"
#include "tools/benchmarks/bench_output.hpp"

namespace thermocell::bench {
namespace {

void plan_case(const std::string& name, const Mesh& mesh, double standoff_mm, int trials) {
  PlanRequest request;
  request.camera = test::thesis_camera();
  request.standoff_mm = standoff_mm;
  request.overlap = 0.1;
  std::vector<double> seconds;
  GeneratedPlan plan;
  for (int t = 0; t < trials; ++t) {
    const auto start = std::chrono::steady_clock::now();
    plan = generate_fields(mesh, request);
    seconds.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  }
  double spread = 0;
  for (const auto& f : plan.fields) spread += f.points_depth_spread_mm;
  emit("plan", name, "fields", static_cast<double>(plan.fields.size()), "fields");
  emit("plan", name, "inner_covered_fraction", plan.inner_covered_fraction, "1");
  emit("plan", name, "points_depth_spread_mm_mean", spread / static_cast<double>(plan.fields.size()), "mm");
  emit("plan", name, "generate_s_median", percentile(seconds, 50), "s");
}

void cad_case(const std::string& name, const std::filesystem::path& file, int trials) {
  std::vector<double> seconds;
  Mesh mesh;
  for (int t = 0; t < trials; ++t) {
    const auto start = std::chrono::steady_clock::now();
    mesh = load_cad_mesh(file);
    seconds.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  }
  double edges = 0;
  for (const auto& tri : mesh.triangles) {
    for (std::size_t e = 0; e < 3; ++e) edges += static_cast<double>((mesh.vertices[tri[e]] - mesh.vertices[tri[(e + 1) % 3]]).norm());
  }
  emit("plan", name, "vertices", static_cast<double>(mesh.vertices.size()), "vertices");
  emit("plan", name, "mean_edge_mm", edges / (3.0 * static_cast<double>(mesh.triangles.size())), "mm");
  emit("plan", name, "load_s_median", percentile(seconds, 50), "s");
}

}  // namespace

int run_plan_bench(int trials) {
  const int n = std::clamp(trials / 100, 1, 5);
  plan_case("demo panel 550 mm", make_cylinder_sector(2000, 1000, 500, 2), 550, n);
  plan_case("fuselage half barrel 1100 mm", make_cylinder_sector(2000, std::numbers::pi * 2000, 2000, 2.77), 1100, 1);
  cad_case("STEP demo part", std::filesystem::path(THERMOCELL_SOURCE_DIR) / "config/parts/fuselage-window.step", n);
  return 0;
}

}  // namespace thermocell::bench
