#pragma once

#include <nlohmann/json.hpp>

#include <algorithm>
#include <vector>

namespace thermocell {

// {mean, median, max, n} of a set of figures, null when there are none: the shape
// of every figure summary in report.json and in the dry run's grade.
inline nlohmann::json summary_statistics(std::vector<double> v) {
  if (v.empty()) return nullptr;
  std::sort(v.begin(), v.end());
  double sum = 0;
  for (double x : v) sum += x;
  return {{"mean", sum / static_cast<double>(v.size())}, {"median", v[v.size() / 2]}, {"max", v.back()}, {"n", v.size()}};
}

}  // namespace thermocell
