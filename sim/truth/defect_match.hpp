#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <vector>

#include "config/scene.hpp"

// Found defects against the defects a scene planted: this serves only the
// simulator's truth (dry runs), so it lives beside the simulator, not in the
// product's reconstruction.
namespace thermocell::sim {

// A found defect is a planted one when its centroid lies within the planted
// defect's radius plus this.
inline constexpr double kDefectMatchMarginMm = 5;

struct FoundDefect {
  int id = 0;
  Eigen::Vector3d centroid_in_part = Eigen::Vector3d::Zero();
};

struct DefectMatch {
  int found = 0;         // FoundDefect::id
  std::size_t planted = 0;  // index into the scene's defects
  double error_mm = 0;   // centroid to the planted centre
  bool fragment = false; // another found defect is nearer to the same planted one
};

struct DefectGrade {
  std::vector<DefectMatch> matches;
  std::vector<FoundDefect> false_positives;
  std::vector<std::size_t> missed;  // planted where the claim says they show, and not found
  std::vector<std::size_t> beyond;  // planted where the claim does not say they show
  std::vector<bool> planted_found;  // per planted defect
  int expected = 0;                 // planted where the claim says they show
  int found = 0;                    // of those, found
  std::vector<double> localisation_mm;  // per planted defect found: its nearest match's error
};

// Each found defect goes to the nearest planted one within reach (its radius plus
// kDefectMatchMarginMm) or is a false positive; the nearest match of each planted
// defect counts for localisation, the others are fragments. `centres` are where
// the planted defects truly are (sim/scene/scene_geometry.hpp place_defects), and
// `claimed` whether the report's detectability claim says each one shows (its
// kind at its depth).
DefectGrade match_defects(const std::vector<FoundDefect>& found, const std::vector<config::PlantedDefect>& planted,
                          const std::vector<Eigen::Vector3d>& centres, const std::vector<bool>& claimed);

}  // namespace thermocell::sim
