#include "sim/pod/pod_study.hpp"

#include <fmt/chrono.h>
#include <fmt/format.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <numbers>
#include <random>
#include <sstream>
#include <thread>

#include "config/part_mesh.hpp"
#include "core/error.hpp"
#include "reconstruction/camera/camera.hpp"
#include "reconstruction/pipeline/pipeline.hpp"
#include "reconstruction/pod/pod_analysis.hpp"
#include "sim/robot/robot_simulator.hpp"
#include "sim/scene/scene_geometry.hpp"
#include "sim/scene/thermal_scene.hpp"
#include "sim/truth/defect_match.hpp"

namespace thermocell::sim {
namespace {

using Kind = config::PlantedDefect::Kind;
constexpr Kind kKinds[] = {Kind::AirGap, Kind::PtfeFilm, Kind::ReleaseFilm, Kind::AluminiumFoil};
// â at or under this is the noise's, not the insert's: in pure noise the strongest
// 8 mm^2 of a 30 mm insert's footprint (about 250 vertices of the demo's 2 mm mesh)
// reach 2.7 sigma (left censoring).
constexpr double kNoiseFloorSigma = 3;
// Phase contrast beyond a quarter turn is no longer told from the wrap (right censoring).
constexpr double kSaturationRad = std::numbers::pi / 2;
// An insert's footprint for â: its radius and this, where the heat's blur still
// carries its contrast.
constexpr double kFootprintMarginMm = 2;

// Where inserts can go on the part: vertices at least kInsertPitchMm apart, far
// enough from the edge, seen by a field of the plan away from the image's border,
// taken greedily in the mesh's order (the generated parts' row order packs them in rows).
std::vector<Eigen::Vector3d> insert_slots(const Mesh& mesh, const config::PlanConfig& plan,
                                          const CameraIntrinsics& camera) {
  const VertexAdjacency adjacency = vertex_adjacency(mesh);
  const std::vector<float> to_edge = boundary_distance(mesh, adjacency, kInsertEdgeMm);
  const double margin_px = 0.1 * camera.width_px;
  std::vector<Eigen::Vector3d> slots;
  for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
    if (to_edge[v] < kInsertEdgeMm) continue;
    const Eigen::Vector3d p = mesh.vertices[v].cast<double>();
    bool apart = true;
    for (const Eigen::Vector3d& s : slots) apart = apart && (s - p).norm() >= kInsertPitchMm;
    if (!apart) continue;
    bool seen = false;
    for (const config::FieldPlan& f : plan.fields) {
      const Eigen::Vector3d in_cam = f.base_from_cam.inverse() * p;
      if (in_cam.z() <= 0) continue;
      const Eigen::Vector2d uv = project(camera, in_cam);
      seen = seen || (uv.x() > margin_px && uv.y() > margin_px && uv.x() < camera.width_px - margin_px &&
                      uv.y() < camera.height_px - margin_px);
    }
    if (seen) slots.push_back(p);
  }
  return slots;
}

struct Panel {
  int index = 0;
  std::vector<std::size_t> inserts;  // into the study's
};

// A field's measurement made in memory: the robot where its error puts it, the
// images of the scene from there, the spots where the projector truly lights them.
FieldInput measure_field(ThermalScene& scene, const config::CellConfig& cell, const config::PlanConfig& plan,
                         const config::FieldPlan& field, const RobotErrorField& robot_error, std::uint64_t seed) {
  const Rigid3d& flange_from_cam = cell.calibration.flange_from_cam;
  const Rigid3d reported_flange = field.base_from_cam * flange_from_cam.inverse();
  const Rigid3d true_base_from_cam = robot_error.error_at(reported_flange, 0) * reported_flange * flange_from_cam *
                                     scene.scene().camera.calibration_error;
  const Rigid3d true_cam_from_part = true_base_from_cam.inverse();

  FieldInput in;
  in.robot.field_id = field.id;
  in.robot.cam_from_part = field.base_from_cam.inverse();
  in.robot.base_from_tool_actual = reported_flange;
  in.truth = true_cam_from_part;
  in.images.field_id = field.id;
  in.images.camera = ViewCamera{cell.calibration.intrinsics, in.robot.cam_from_part};
  std::uint64_t layer_seed = seed;
  for (const config::LockInStep& step : plan.lockin) {
    const int frames =
        std::max(1, static_cast<int>(std::lround(step.measurement_periods * step.frame_rate_hz / step.frequency_hz)));
    in.images.layers.push_back(scene.lockin_images(true_cam_from_part, step.frequency_hz, plan.excitation.amplitude_pct,
                                                   frames, ++layer_seed * 0x9E3779B97F4A7C15ull));
  }
  std::mt19937_64 random(seed ^ 0x73706f7473ull);
  std::normal_distribution<double> spot_error(0, kSpotSigmaPx);
  const CameraIntrinsics& truth_lens = scene.scene().camera.true_intrinsics;
  for (std::size_t i = 0; i < field.reference_points_in_part.size(); ++i) {
    SpotRecord s;
    s.index = static_cast<int>(i);
    s.point_in_part = field.reference_points_in_part[i];
    s.predicted_px = project(cell.calibration.intrinsics, in.robot.cam_from_part * s.point_in_part);
    const Eigen::Vector3d lit = true_cam_from_part * scene.true_mark_point(s.point_in_part);
    const Eigen::Vector2d px = project(truth_lens, lit) + Eigen::Vector2d(spot_error(random), spot_error(random));
    s.found =
        lit.z() > 0 && px.x() >= 0 && px.y() >= 0 && px.x() < truth_lens.width_px && px.y() < truth_lens.height_px;
    if (s.found) {
      s.pixel = px;
      s.ncc = 1;
      s.peak_snr = 50;
    } else {
      s.reason = "outside the image";
    }
    in.spots.push_back(s);
  }
  return in;
}

// Per insert, â: the detector's own signal (texture.hpp detect_defects, which
// seeds a defect where min_area_mm2 of vertices stand above its threshold): the
// |contrast| that the insert's strongest min_area_mm2 of vertices all reach, over the
// layer's noise sigma, on its best layer. â above the threshold in sigmas is what
// the detector needs; what joins, merges and matches the seeds decides the hit.
// Also the false calls and the sound area seen.
}  // namespace

PodSignals pod_signals(const Mesh& mesh, const ReconstructionSummary& summary, const config::SceneConfig& scene,
                       const DefectOptions& options) {
  PodSignals r;
  const std::vector<PlacedDefect> placed = place_defects(scene, mesh);
  const std::size_t n = scene.defects.size();
  r.a_hat.assign(n, 0);
  r.best_frequency_hz.assign(n, 0);
  const std::vector<float> areas = vertex_areas(mesh);
  // Each insert's vertices (within its radius and kFootprintMarginMm: the heat's
  // blur), and which vertices lie within any insert's match reach (not sound).
  std::vector<std::vector<std::uint32_t>> footprint(n);
  std::vector<char> near_insert(mesh.vertices.size(), 0);
  for (std::size_t i = 0; i < n; ++i) {
    const double radius = scene.defects[i].size_mm / 2;
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
      const double d = (mesh.vertices[v].cast<double>() - placed[i].nominal).norm();
      if (d <= radius + kFootprintMarginMm) footprint[i].push_back(static_cast<std::uint32_t>(v));
      if (d <= radius + kDefectMatchMarginMm) near_insert[v] = 1;
    }
  }
  for (std::size_t l = 0; l < summary.layers.size(); ++l) {
    const std::vector<float> contrast =
        phase_contrast(mesh, summary.layers[l].values->phase, options.background_radius_mm);
    const auto sigma = robust_sigma(contrast);
    r.layer_sigma_rad.push_back(sigma.value_or(NAN));
    if (!sigma || *sigma <= 0) continue;
    r.quietest_sigma_rad = std::min(r.quietest_sigma_rad, *sigma);
    for (std::size_t i = 0; i < n; ++i) {
      std::vector<std::pair<float, float>> strength;  // |contrast|, area
      for (const std::uint32_t v : footprint[i]) {
        if (std::isfinite(contrast[v])) strength.emplace_back(std::abs(contrast[v]), areas[v]);
      }
      std::sort(strength.begin(), strength.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
      double area = 0, reached = 0;
      for (const auto& [value, a] : strength) {
        area += a;
        reached = value;
        if (area >= options.min_area_mm2) break;
      }
      if (area < options.min_area_mm2) reached = 0;  // unseen
      const double a_hat = reached / *sigma;
      if (a_hat > r.a_hat[i]) {
        r.a_hat[i] = a_hat;
        r.best_frequency_hz[i] = summary.layers[l].frequency_hz;
      }
    }
  }
  const VertexAdjacency adjacency = vertex_adjacency(mesh);
  const std::vector<float> to_edge = boundary_distance(mesh, adjacency, options.edge_margin_mm);
  // Seen: a phase on the first layer (every layer sees the same vertices).
  double sound_mm2 = 0;
  if (!summary.layers.empty()) {
    const std::vector<float>& seen = summary.layers.front().values->phase;
    for (std::size_t v = 0; v < seen.size(); ++v) {
      if (std::isfinite(seen[v]) && !near_insert[v] && to_edge[v] >= options.edge_margin_mm) sound_mm2 += areas[v];
    }
  }
  r.sound_area_m2 = sound_mm2 * 1e-6;

  std::vector<FoundDefect> found;
  for (const Defect& d : summary.defects) found.push_back({d.id, d.centroid_in_part});
  std::vector<Eigen::Vector3d> centres;
  for (const PlacedDefect& p : placed) centres.push_back(p.nominal);
  const DefectGrade grade = match_defects(found, scene.defects, centres, std::vector<bool>(n, true));
  r.hit = grade.planted_found;
  r.false_calls = static_cast<int>(grade.false_positives.size());
  return r;
}

PodSignals in_memory_signals(const config::CellConfig& cell, const config::PlanConfig& plan,
                             const config::SceneConfig& scene, const Mesh& mesh) {
  const PipelineSettings settings = config::pipeline_settings(plan);
  const SteadyClock clock;
  ThermalScene world(scene, cell.calibration.flange_from_cam, {}, clock);
  const RobotErrorField robot_error(scene.robot_error, scene.seed);
  ReconstructionPipeline pipeline(mesh, cell.calibration.intrinsics, settings);
  for (const config::FieldPlan& field : plan.fields) {
    pipeline.add_field(
        measure_field(world, cell, plan, field, robot_error, scene.seed * 7919 + static_cast<std::uint64_t>(field.id)));
  }
  return pod_signals(mesh, pipeline.finish(), scene, settings.defects);
}

std::string utc_now() {
  return fmt::format("{:%FT%TZ}", fmt::gmtime(std::chrono::system_clock::to_time_t(std::chrono::system_clock::now())));
}

pod::AhatLimits pod_limits(double threshold_sigma, double quietest_sigma_rad) {
  return {threshold_sigma, kNoiseFloorSigma,
          std::isfinite(quietest_sigma_rad) && quietest_sigma_rad > 0 ? kSaturationRad / quietest_sigma_rad : 0};
}

PodStudy run_pod_study(const config::CellConfig& cell, const config::PlanConfig& plan,
                       const PodStudySettings& settings) {
  const auto started = std::chrono::steady_clock::now();
  if (!cell.scene)
    throw Error(cell.file.string() +
                ": the cell simulates nothing (no simulation.scene): no error sources to study with");
  if (plan.fields.empty() || plan.lockin.empty())
    throw Error(plan.file.string() + ": the plan has no field or no lock-in step");
  if (settings.inserts_per_kind < 1) throw Error("POD study: --inserts must be at least 1");
  const Mesh mesh = config::build_part_mesh(plan.part);
  const double thickness = plan.thickness_mm > 0 ? plan.thickness_mm : cell.scene->material.thickness_mm;
  const double deepest = settings.max_depth_mm > 0 ? std::min(settings.max_depth_mm, thickness - kDeepestMarginMm)
                                                   : thickness - kDeepestMarginMm;
  if (deepest <= settings.min_depth_mm)
    throw Error(fmt::format("POD study: the laminate ({} mm) is too thin for inserts", thickness));
  const std::vector<Eigen::Vector3d> slots = insert_slots(mesh, plan, cell.calibration.intrinsics);
  if (slots.empty()) throw Error(plan.file.string() + ": the part has no room for an insert seen by a field");

  PodStudy study;
  std::mt19937_64 random(settings.seed);
  std::uniform_real_distribution<double> log_diameter(std::log(settings.min_diameter_mm),
                                                      std::log(settings.max_diameter_mm));
  std::uniform_real_distribution<double> depth(settings.min_depth_mm, deepest);
  for (const Kind kind : kKinds) {
    for (int i = 0; i < settings.inserts_per_kind; ++i) {
      PodInsert insert;
      insert.defect.kind = kind;
      insert.defect.shape = config::PlantedDefect::Shape::Circle;
      insert.defect.size_mm = std::exp(log_diameter(random));
      insert.defect.depth_mm = depth(random);
      study.inserts.push_back(insert);
    }
  }
  // Kinds mixed over the panels, so that each panel's noise and errors fall on all.
  std::shuffle(study.inserts.begin(), study.inserts.end(), random);
  std::vector<Panel> panels;
  for (std::size_t i = 0; i < study.inserts.size(); ++i) {
    if (i % slots.size() == 0) panels.push_back({static_cast<int>(panels.size()), {}});
    PodInsert& insert = study.inserts[i];
    insert.panel = panels.back().index;
    insert.defect.center_in_part = slots[i % slots.size()];
    insert.defect.id = fmt::format("P{}-{}", insert.panel, panels.back().inserts.size() + 1);
    panels.back().inserts.push_back(i);
  }

  const PipelineSettings pipeline_settings = config::pipeline_settings(plan);
  std::mutex mutex;  // study's counters and the progress
  std::atomic<std::size_t> next{0};
  std::size_t done = 0;
  std::exception_ptr failure;
  double quietest_sigma = std::numeric_limits<double>::infinity();
  const auto work = [&] {
    for (std::size_t p = next++; p < panels.size(); p = next++) {
      try {
        config::SceneConfig scene = *cell.scene;
        scene.part = plan.part;
        scene.seed = settings.seed * 1000003 + static_cast<std::uint64_t>(p);
        scene.defects.clear();
        for (const std::size_t i : panels[p].inserts) scene.defects.push_back(study.inserts[i].defect);
        const PodSignals r = in_memory_signals(cell, plan, scene, mesh);
        const std::lock_guard lock(mutex);
        for (std::size_t k = 0; k < panels[p].inserts.size(); ++k) {
          PodInsert& insert = study.inserts[panels[p].inserts[k]];
          insert.a_hat = r.a_hat[k];
          insert.best_frequency_hz = r.best_frequency_hz[k];
          insert.hit = r.hit[k];
        }
        study.false_calls += r.false_calls;
        quietest_sigma = std::min(quietest_sigma, r.quietest_sigma_rad);
        study.sound_area_m2 += r.sound_area_m2;
        study.fields += static_cast<int>(plan.fields.size());
        done += panels[p].inserts.size();
        if (settings.progress) settings.progress(done, study.inserts.size());
      } catch (...) {
        const std::lock_guard lock(mutex);
        if (!failure) failure = std::current_exception();
        next = panels.size();
      }
    }
  };
  std::vector<std::thread> threads;
  for (int t = 1; t < std::max(1, settings.threads); ++t) threads.emplace_back(work);
  work();
  for (std::thread& t : threads) t.join();
  if (failure) std::rethrow_exception(failure);

  study.panels = static_cast<int>(panels.size());
  study.limits = pod_limits(pipeline_settings.defects.threshold_sigma, quietest_sigma);
  study.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  study.provenance = {{"cell", cell.file.string()},
                      {"plan", plan.file.string()},
                      {"scene", cell.scene->file.string()},
                      {"seed", settings.seed},
                      {"date", utc_now()},
                      {"inserts_per_kind", settings.inserts_per_kind},
                      {"diameter_mm", {settings.min_diameter_mm, settings.max_diameter_mm}},
                      {"depth_mm", {settings.min_depth_mm, deepest}},
                      {"panels", study.panels},
                      {"fields", study.fields},
                      {"images", "in memory (ThermalScene::lockin_images)"}};
  return study;
}

nlohmann::json analyse_pod_study(const PodStudy& study) {
  using nlohmann::json;
  const auto fit_json = [](const pod::PodFit& f) {
    json j = {{"model", f.model},
              {"n", f.n},
              {"hits", f.hits},
              {"sizes_mm", {f.smallest_mm, f.largest_mm}},
              {"fitted", f.fitted}};
    if (f.parameters.size() > 0) {
      j["parameters"] = std::vector<double>(f.parameters.data(), f.parameters.data() + f.parameters.size());
      json rows = json::array();
      for (Eigen::Index r = 0; r < f.covariance.rows(); ++r) {
        std::vector<double> row;
        for (Eigen::Index c = 0; c < f.covariance.cols(); ++c) row.push_back(f.covariance(r, c));
        rows.push_back(row);
      }
      j["covariance"] = rows;
    }
    if (f.model == "ahat_vs_a") {
      j["parameter_names"] = {"b0", "b1", "tau"};
      j["left_censored"] = f.left_censored;
      j["right_censored"] = f.right_censored;
    } else {
      j["parameter_names"] = {"b0", "b1"};
    }
    if (f.fitted) {
      j["mu"] = f.mu;
      j["sigma"] = f.sigma;
    }
    j["a50_mm"] = f.a50 ? json(*f.a50) : json(nullptr);
    j["a90_mm"] = f.a90 ? json(*f.a90) : json(nullptr);
    j["a90_95_mm"] = f.a90_95 ? json(*f.a90_95) : json(nullptr);
    if (!f.method.empty()) j["a90_95_method"] = f.method;
    if (!f.problem.empty()) j["problem"] = f.problem;
    return j;
  };
  json bands = json::array();
  double deepest = 0;
  for (const PodInsert& i : study.inserts) deepest = std::max(deepest, i.defect.depth_mm);
  for (const Kind kind : kKinds) {
    for (double from = 0; from < deepest; from += kPodBandMm) {
      std::vector<pod::Observation> data;
      for (const PodInsert& i : study.inserts) {
        if (i.defect.kind != kind || i.defect.depth_mm < from || i.defect.depth_mm >= from + kPodBandMm) continue;
        data.push_back({i.defect.size_mm, i.a_hat, i.hit});
      }
      const pod::AhatLimits& limits = study.limits;
      bands.push_back({{"kind", std::string(config::to_string(kind))},
                       {"depth_mm", {from, from + kPodBandMm}},
                       {"ahat_vs_a", fit_json(pod::fit_ahat_vs_a(data, limits))},
                       {"hit_miss", fit_json(pod::fit_hit_miss(data))},
                       {"decision_threshold", limits.decision},
                       {"censoring", {{"noise_floor", limits.noise_floor}, {"saturation", limits.saturation}}}});
    }
  }
  const double per_m2 = study.sound_area_m2 > 0 ? study.false_calls / study.sound_area_m2 : 0;
  return {{"format", "thermocell-pod-v1"},
          {"study", study.provenance},
          {"a_hat",
           "the detector's signal: the |phase contrast| the strongest min_area_mm2 of an insert's footprint (its "
           "radius and 2 mm) all reach, in units of its layer's noise sigma, on the layer where it is largest"},
          {"bands", bands},
          {"false_calls", {{"count", study.false_calls}, {"sound_area_m2", study.sound_area_m2}, {"per_m2", per_m2}}},
          {"seconds", study.seconds}};
}

std::string pod_csv(const PodStudy& study) {
  std::string out = "kind,diameter_mm,depth_mm,a_hat,hit\n";
  for (const PodInsert& i : study.inserts) {
    // Six decimals: the refit must put every insert in the band the study did.
    out += fmt::format("{},{:.6f},{:.6f},{:.6f},{}\n", config::to_string(i.defect.kind), i.defect.size_mm,
                       i.defect.depth_mm, i.a_hat, i.hit ? 1 : 0);
  }
  return out;
}

std::vector<PodInsert> read_pod_csv(const std::string& text, const std::string& file_name) {
  std::istringstream in(text);
  std::string line;
  int number = 0;
  std::vector<PodInsert> inserts;
  const auto fail = [&](const std::string& what) { throw Error(fmt::format("{}:{}: {}", file_name, number, what)); };
  while (std::getline(in, line)) {
    ++number;
    if (number == 1) {
      if (line != "kind,diameter_mm,depth_mm,a_hat,hit")
        fail("the header must read kind,diameter_mm,depth_mm,a_hat,hit");
      continue;
    }
    if (line.empty()) continue;
    std::vector<std::string> cells;
    std::stringstream row(line);
    for (std::string cell; std::getline(row, cell, ',');) cells.push_back(cell);
    if (cells.size() != 5) fail(fmt::format("{} columns where 5 are needed", cells.size()));
    PodInsert insert;
    bool known = false;
    for (const Kind kind : kKinds) {
      if (cells[0] == config::to_string(kind)) {
        insert.defect.kind = kind;
        known = true;
      }
    }
    if (!known) fail("unknown insert kind '" + cells[0] + "'");
    try {
      std::size_t used = 0;
      const auto number_of = [&](const std::string& cell) {
        const double v = std::stod(cell, &used);
        if (used != cell.size() || !std::isfinite(v)) throw std::invalid_argument(cell);
        return v;
      };
      insert.defect.size_mm = number_of(cells[1]);
      insert.defect.depth_mm = number_of(cells[2]);
      insert.a_hat = number_of(cells[3]);
    } catch (const std::exception&) {
      fail("diameter_mm, depth_mm and a_hat must be numbers");
    }
    if (cells[4] != "0" && cells[4] != "1") fail("hit must be 0 or 1");
    if (!(insert.defect.size_mm > 0)) fail("diameter_mm must be positive");
    insert.hit = cells[4] == "1";
    inserts.push_back(insert);
  }
  if (number == 0) fail("empty: no header");
  return inserts;
}

}  // namespace thermocell::sim
