#pragma once

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <string>
#include <vector>

// One figure a line, as ARCHITECTURE.md "Benchmarks" specifies.
namespace thermocell::bench {

inline void emit(const std::string& bench, const std::string& case_name, const std::string& metric, double value,
                 const std::string& unit) {
  nlohmann::json line;
  line["bench"] = bench;
  line["case"] = case_name;
  line["metric"] = metric;
  line["value"] = std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr);
  line["unit"] = unit;
  std::cout << line.dump() << "\n";
}

inline double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? NAN : s / static_cast<double>(v.size());
}

inline double percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const auto index = static_cast<std::size_t>(std::ceil(p / 100.0 * static_cast<double>(v.size()))) - 1;
  return v[std::min(index, v.size() - 1)];
}

}  // namespace thermocell::bench
