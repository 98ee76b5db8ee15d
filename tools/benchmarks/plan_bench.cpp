// tools/bench plan: plan generation on the demo panel (30 hand-made fields in the
// thesis) and on the thesis' fuselage half barrel (1.64 million vertices, 105
// hand-made fields at 1.0-1.2 m): fields, coverage, reference point depth spread,
// and time.
#include <chrono>
#include <numbers>

#include "reconstruction/plan_generator.hpp"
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

}  // namespace

int run_plan_bench(int trials) {
  const int n = std::clamp(trials / 100, 1, 5);
  plan_case("demo panel 550 mm", make_cylinder_sector(2000, 1000, 500, 2), 550, n);
  plan_case("fuselage half barrel 1100 mm", make_cylinder_sector(2000, std::numbers::pi * 2000, 2000, 2.77), 1100, 1);
  return 0;
}

}  // namespace thermocell::bench
