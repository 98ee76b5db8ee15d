#include "sim/truth/defect_match.hpp"

#include <algorithm>
#include <limits>
#include <optional>
#include <stdexcept>

namespace thermocell::sim {

DefectGrade match_defects(const std::vector<FoundDefect>& found, const std::vector<config::PlantedDefect>& planted,
                          const std::vector<Eigen::Vector3d>& centres, const std::vector<bool>& claimed) {
  if (centres.size() != planted.size() || claimed.size() != planted.size()) {
    throw std::invalid_argument("match_defects: one centre and one claim per planted defect");
  }
  DefectGrade g;
  g.planted_found.assign(planted.size(), false);
  std::vector<double> best(planted.size(), std::numeric_limits<double>::infinity());
  for (const FoundDefect& d : found) {
    std::optional<std::size_t> nearest;
    double nearest_mm = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < planted.size(); ++i) {
      const double distance = (d.centroid_in_part - centres[i]).norm();
      if (distance <= planted[i].size_mm / 2 + kDefectMatchMarginMm && distance < nearest_mm) {
        nearest = i;
        nearest_mm = distance;
      }
    }
    if (!nearest) {
      g.false_positives.push_back(d);
      continue;
    }
    g.planted_found[*nearest] = true;
    best[*nearest] = std::min(best[*nearest], nearest_mm);
    g.matches.push_back({d.id, *nearest, nearest_mm, false});
  }
  for (DefectMatch& m : g.matches) m.fragment = m.error_mm > best[m.planted];
  for (double e : best) {
    if (e < std::numeric_limits<double>::infinity()) g.localisation_mm.push_back(e);
  }
  for (std::size_t i = 0; i < planted.size(); ++i) {
    if (!claimed[i]) {
      g.beyond.push_back(i);
      continue;
    }
    ++g.expected;
    if (g.planted_found[i]) {
      ++g.found;
    } else {
      g.missed.push_back(i);
    }
  }
  return g;
}

}  // namespace thermocell::sim
