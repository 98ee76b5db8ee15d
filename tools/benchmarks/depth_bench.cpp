// tools/bench depth: the depth inversion (reconstruction/model/thermal.hpp invert_depth)
// of one defect at the demo plan's three frequencies, without an outline (the 1D
// limit) and with outlines from narrow to wide, where the lateral heat flow's
// centre factor is worked out for each diameter tried. The report inverts each
// defect once, on a reconstruction worker, when a job completes.
#include <algorithm>
#include <chrono>
#include <string>
#include <vector>

#include "reconstruction/model/thermal.hpp"
#include "tools/benchmarks/bench_output.hpp"

namespace thermocell::bench {

int run_depth_bench(int trials) {
  const Laminate demo{4, 0.6, 0.4};
  const std::vector<double> frequencies{0.4, 0.1, 0.05}, sigmas{0.0116, 0.0043, 0.0031};
  // The demo's narrow air gap D8 as its report gave it (phase-image sign, rad).
  const std::vector<double> contrasts{-0.0167, 0.0670, 0.0705};
  const int n = std::min(trials, 20);
  for (const double outline : {0.0, 6.0, 25.0, 60.0}) {
    std::vector<double> ms;
    double depth = 0;
    for (int t = 0; t < n; ++t) {
      const auto start = std::chrono::steady_clock::now();
      depth = invert_depth(demo, frequencies, contrasts, sigmas, {outline, 4}).depth_mm;
      ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
    }
    const std::string name = outline > 0 ? "outline " + std::to_string(static_cast<int>(outline)) + " mm, anisotropy 4"
                                         : "no outline (1D)";
    emit("depth", name, "invert_ms_median", percentile(ms, 50), "ms");
    emit("depth", name, "invert_ms_max", percentile(ms, 100), "ms");
    emit("depth", name, "depth_mm", depth, "mm");
  }
  return 0;
}

}  // namespace thermocell::bench
