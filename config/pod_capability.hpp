#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

// The detection capability a POD study established (thermocell-sim pod writes its
// pod.json; sim/pod/pod_study.hpp), as a plan names it (`pod: FILE`) and the report
// states it: per insert kind and depth band, the a90/95 of the hit/miss model (the
// cell's whole rule: threshold, area and merging) and of the â-vs-a model (the
// threshold alone), or why the band has none.
namespace thermocell::config {

struct PodBand {
  std::string kind;  // an insert kind: air_gap, ptfe_film, release_film, aluminium_foil
  double depth_from_mm = 0, depth_to_mm = 0;
  std::size_t n = 0;
  std::optional<double> a90_mm, a90_95_mm;   // hit/miss
  std::string method;                        // of a90_95_mm: likelihood_ratio, or 29_of_29 where every flaw was found
  std::optional<double> ahat_a90_95_mm;      // â vs a
  std::string problem;                       // hit/miss: why no a90/95
  std::vector<std::filesystem::path> plots;  // absolute
};

struct PodCapability {
  std::filesystem::path file;
  std::string date;
  std::uint64_t seed = 0;
  std::string scene;
  int inserts_per_kind = 0;
  double false_calls_per_m2 = 0;
  double sound_area_m2 = 0;
  std::vector<PodBand> bands;
  // The band of `kind` holding `depth_mm`; nothing beyond the study's depths.
  const PodBand* band(std::string_view kind, double depth_mm) const;
};

// Throws Error naming the file and the member that is missing or wrong.
PodCapability load_pod_capability(const std::filesystem::path& file);

}  // namespace thermocell::config
