#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "config/cell.hpp"
#include "config/plan.hpp"
#include "config/scene.hpp"
#include "reconstruction/pipeline/pipeline.hpp"
#include "reconstruction/pod/pod_analysis.hpp"

// The model-assisted POD study of a plan (MIL-HDBK-1823A appendix H, "model-assisted
// POD"): inserts drawn over kind, diameter and depth, planted in copies of the plan's
// part with the cell scene's error sources (noise, fixed pattern, bad pixels, lamp
// pattern, part deviation, robot and calibration errors, the projector's pose error),
// each field's lock-in images made in memory by the scene (ThermalScene::lockin_images),
// and the cell's own reconstruction and detection run on them
// (ReconstructionPipeline): no second detector. Per insert, the detector's signal â
// and whether a reported defect matches it; per panel, the false calls on the sound
// area.
namespace thermocell::sim {

struct PodStudySettings {
  int inserts_per_kind = 100;
  std::uint64_t seed = 1;
  double min_diameter_mm = 2, max_diameter_mm = 30;  // log-uniform
  double min_depth_mm = 0.1;                         // uniform, to max_depth_mm
  double max_depth_mm = 0;                           // 0: the laminate's thickness less kDeepestMarginMm
  int threads = 2;                                   // panels in parallel
  // After each panel: inserts done, inserts in all.
  std::function<void(std::size_t done, std::size_t total)> progress;
};
inline constexpr double kDeepestMarginMm = 0.5;
// Insert centres at least this far apart: two of the largest (30 mm) keep 30 mm of
// sound laminate between them, more than ten diffusion lengths at the lowest plan
// frequency (1.6 mm at 0.05 Hz), so none shades another's contrast.
inline constexpr double kInsertPitchMm = 60;
// And this far from the part's edge, where the detector does not look (its 10 mm
// edge margin) plus the largest radius and a background cell.
inline constexpr double kInsertEdgeMm = 45;
// The laser spots' detection error in the in-memory fields (sigma per axis, px),
// the spot finder's on the demo's rendered marks.
inline constexpr double kSpotSigmaPx = 0.1;

struct PodInsert {
  config::PlantedDefect defect;  // its kind, diameter (size_mm), depth and centre as planted
  int panel = 0;
  double a_hat = 0;              // the detector's signal over the layer's noise sigma, best layer (pod_study.cpp)
  double best_frequency_hz = 0;  // the layer of a_hat
  bool hit = false;              // a reported defect matches it (sim/truth/defect_match.hpp)
};

struct PodStudy {
  std::vector<PodInsert> inserts;
  int panels = 0;
  int fields = 0;
  int false_calls = 0;       // reported defects matching no insert
  double sound_area_m2 = 0;  // seen area outside every insert's match reach, over all panels
  // The detector's threshold in sigmas (â_dec), â's noise floor, and its saturation:
  // a phase contrast of a quarter turn over the quietest layer's sigma.
  pod::AhatLimits limits;
  double seconds = 0;
  nlohmann::json provenance;  // cell, plan, scene, seed, date
};

// What a reconstruction shows of a scene's planted defects: per defect â (the
// detector's signal over its layer's noise sigma, on the best layer: pod_study.cpp)
// and whether a reported defect matches it; the reported defects matching none, and
// the sound area seen (outside every defect's match reach and the detector's edge
// margin); each layer's noise sigma.
struct PodSignals {
  std::vector<double> a_hat, best_frequency_hz;
  std::vector<bool> hit;
  int false_calls = 0;
  double sound_area_m2 = 0;
  std::vector<double> layer_sigma_rad;
  double quietest_sigma_rad = std::numeric_limits<double>::infinity();
};
// From any reconstruction of the scene: a study's fields made in memory, or a dry
// run's job re-processed (thermocell-sim pod-compare).
PodSignals pod_signals(const Mesh& mesh, const ReconstructionSummary& summary, const config::SceneConfig& scene,
                       const DefectOptions& options);
// The plan's fields of `scene` made in memory and reconstructed by the cell's
// pipeline, then scored. `mesh`: the plan's part.
PodSignals in_memory_signals(const config::CellConfig& cell, const config::PlanConfig& plan,
                             const config::SceneConfig& scene, const Mesh& mesh);

// The â limits of a study: the detector's threshold in sigmas (â_dec), the noise
// floor, and saturation (a quarter turn of phase over the quietest layer's sigma).
pod::AhatLimits pod_limits(double threshold_sigma, double quietest_sigma_rad);
// Now, as a study's date: YYYY-MM-DDTHH:MM:SSZ.
std::string utc_now();

// Throws Error when the cell has no scene, the plan no field, or the part no room for an insert.
PodStudy run_pod_study(const config::CellConfig& cell, const config::PlanConfig& plan,
                       const PodStudySettings& settings);

// The MIL-HDBK-1823A analysis of a study (pod_analysis.hpp), per insert kind and
// depth band of kPodBandMm: both models, their parameters and covariance, the
// decision threshold and censoring limits, n, a50, a90, a90/95 or why none; the false
// calls per square metre; the study's provenance. pod.json's document.
inline constexpr double kPodBandMm = 0.5;
nlohmann::json analyse_pod_study(const PodStudy& study);

// pod.csv: kind,diameter_mm,depth_mm,a_hat,hit.
std::string pod_csv(const PodStudy& study);
// Reads pod.csv back (for refits and the plots of a stored study); throws Error naming the line.
std::vector<PodInsert> read_pod_csv(const std::string& text, const std::string& file_name);

}  // namespace thermocell::sim
