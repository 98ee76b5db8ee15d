#include "controller/report.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>

#include "reconstruction/field_io.hpp"

namespace thermocell::controller {
using nlohmann::json;

namespace {

json point_json(const Eigen::Vector3d& p) { return {p.x(), p.y(), p.z()}; }


// Shallow (first layer) to deep (last): the depth class a defect is reported in.
std::string depth_class(std::size_t layer, std::size_t layers) {
  if (layers <= 1) return "surface";
  if (layer == 0) return "shallow";
  return layer + 1 == layers ? "deep" : "middle";
}

struct FieldTimes {
  double started = std::numeric_limits<double>::quiet_NaN();
  double complete = std::numeric_limits<double>::quiet_NaN();
  json summary = json::object();
};

json statistics(std::vector<double> v) {
  if (v.empty()) return nullptr;
  std::sort(v.begin(), v.end());
  double sum = 0;
  for (double x : v) sum += x;
  return {{"mean", sum / static_cast<double>(v.size())}, {"median", v[v.size() / 2]}, {"max", v.back()}, {"n", v.size()}};
}

}  // namespace

double detectable_depth_mm(const config::PlanConfig& plan) {
  double lowest = std::numeric_limits<double>::infinity();
  for (const auto& step : plan.lockin) lowest = std::min(lowest, step.frequency_hz);
  if (!std::isfinite(lowest) || plan.diffusivity_mm2_s <= 0) return 0;
  return 2 * std::sqrt(plan.diffusivity_mm2_s / (std::numbers::pi * lowest));
}

json build_report(const ReportInputs& in) {
  const config::PlanConfig& plan = *in.plan;
  const ReconstructionSummary& r = *in.reconstruction;
  json report;
  report["format"] = "thermocell-report-v1";
  report["plan"] = {{"name", plan.name}, {"pose_method", std::string(config::to_string(plan.pose_method))},
                    {"fields", plan.fields.size()}, {"field_order", std::string(config::to_string(plan.field_order))}};

  // Timings and lock-in figures from the journal (daemon clock, seconds).
  std::map<int, FieldTimes> times;
  std::string order;
  double first = std::numeric_limits<double>::quiet_NaN(), last = first;
  for (const json& record : in.journal) {
    const std::string event = record.value("event", "");
    const double t = record.value("t", 0.0);
    if (event == "started" || event == "resumed") first = std::isnan(first) ? t : first;
    if (event == "order") order = record.value("detail", "");
    if (event == "field_started") times[std::stoi(record.value("detail", "0"))].started = t;
    if (event == "field_complete") {
      const int id = record.value("field", 0);
      times[id].complete = t;
      times[id].summary = record;
      last = t;
    }
  }
  report["order"] = order;

  json fields = json::array();
  std::vector<double> pnp_rms, est_error, disagreement, truth_error, robot_truth_error, field_seconds;
  std::uint64_t frames_lost = 0;
  std::map<double, std::vector<double>> phase_offsets;
  for (const FieldReconstruction& f : r.fields) {
    json o = {{"field", f.field_id}, {"reconstructed", f.ok}, {"pose_method", std::string(config::to_string(f.method))},
              {"spots_found", f.spots_found}, {"spots", f.spots_total}, {"visible_vertices", f.visible_vertices},
              {"reconstruction_s", f.seconds}};
    if (!f.problem.empty()) o["problem"] = f.problem;
    for (const auto& [frequency, offset] : f.phase_offset_rad) {
      o["phase_offset_rad"][frequency_name(frequency)] = offset;
      phase_offsets[frequency].push_back(offset);
    }
    if (f.pnp && f.pnp->ok) {
      o["pnp"] = {{"solver", std::string(to_string(f.pnp->method))}, {"rms_px", f.pnp->rms_px},
                  {"est_error_mm", f.pnp->est_error_mm}, {"outliers", f.pnp->outliers.size()},
                  {"coplanarity_ratio", f.pnp->coplanarity.singular_value_ratio}};
      pnp_rms.push_back(f.pnp->rms_px);
      est_error.push_back(f.pnp->est_error_mm);
    }
    if (f.robot_vs_pnp) {
      o["robot_vs_pnp"] = to_json(*f.robot_vs_pnp);
      disagreement.push_back(f.robot_vs_pnp->mean_mm);
    }
    if (f.error_vs_truth) {
      o["pose_error_mm"] = to_json(*f.error_vs_truth);
      o["robot_pose_error_mm"] = to_json(*f.robot_vs_truth);
      truth_error.push_back(f.error_vs_truth->mean_mm);
      robot_truth_error.push_back(f.robot_vs_truth->mean_mm);
    }
    const auto t = times.find(f.field_id);
    if (t != times.end()) {
      const double seconds = t->second.complete - t->second.started;
      if (std::isfinite(seconds)) {
        o["measured_s"] = seconds;
        field_seconds.push_back(seconds);
      }
      if (t->second.summary.contains("lockin")) {
        o["lockin"] = t->second.summary["lockin"];
        for (const auto& l : t->second.summary["lockin"]) frames_lost += l.value("frames_lost", std::uint64_t{0});
      }
    }
    fields.push_back(std::move(o));
  }
  report["fields"] = std::move(fields);
  report["poses"] = {{"pnp_rms_px", statistics(pnp_rms)},
                     {"pnp_est_error_mm", statistics(est_error)},
                     {"robot_vs_pnp_mm", statistics(disagreement)}};

  json defects = json::array();
  for (const Defect& d : r.defects) {
    defects.push_back({{"id", d.id},
                       {"centroid_mm", point_json(d.centroid_in_part)},
                       {"area_mm2", d.area_mm2},
                       {"equivalent_diameter_mm", d.equivalent_diameter_mm},
                       {"depth_mm", d.depth_mm},
                       {"depth_class", depth_class(d.depth_layer, r.layers.size())},
                       {"phase_contrast_rad", d.contrast_rad},
                       {"layers", d.layers},
                       {"fields", d.fields}});
  }
  report["defects"] = std::move(defects);
  json layers = json::array();
  for (const auto& l : r.layers) layers.push_back({{"frequency_hz", l.frequency_hz}, {"depth_mm", l.depth_mm}});
  report["layers"] = std::move(layers);
  report["coverage"] = {{"vertices", r.coverage.vertices}, {"unseen_vertices", r.coverage.unseen_vertices},
                        {"area_mm2", r.coverage.area_mm2}, {"seen_fraction", r.coverage.seen_fraction()}};
  json files = json::array();
  for (const auto& f : r.files) files.push_back(f.filename().string());
  report["model_files"] = std::move(files);
  report["timings"] = {{"measurement_s", std::isfinite(last - first) ? json(last - first) : json(nullptr)},
                       {"field_s", statistics(field_seconds)},
                       {"model_build_s", r.finish_seconds},
                       {"wall_s", in.wall_seconds}};
  report["devices"] = in.devices;
  report["devices"]["frames_lost"] = frames_lost;
  // The spread of the fields' sound-area phase at one frequency: the lamps' phase
  // reference error (and any drift of the lamp lag) over the job.
  for (const auto& [frequency, offsets] : phase_offsets) {
    double mean = 0, square = 0;
    for (double o : offsets) mean += o / static_cast<double>(offsets.size());
    for (double o : offsets) square += (o - mean) * (o - mean) / static_cast<double>(offsets.size());
    report["devices"]["lamps"]["phase_reference_spread_mrad"][frequency_name(frequency)] = 1000 * std::sqrt(square);
  }

  if (in.truth != nullptr) {
    const double detectable = detectable_depth_mm(plan);
    json truth;
    truth["scene"] = in.truth->name;
    truth["detectable_depth_mm"] = detectable;
    json matches = json::array();
    json false_positives = json::array();
    std::vector<bool> planted_found(in.truth->defects.size(), false);
    // The nearest reported defect of each planted one is its match; others near it
    // are fragments (listed, not in the localisation figure).
    std::vector<double> best_error(in.truth->defects.size(), std::numeric_limits<double>::infinity());
    for (const Defect& d : r.defects) {
      std::optional<std::size_t> best;
      double best_distance = std::numeric_limits<double>::infinity();
      for (std::size_t i = 0; i < in.truth->defects.size(); ++i) {
        const auto& p = in.truth->defects[i];
        const double distance = (d.centroid_in_part - p.center_in_part).norm();
        if (distance <= p.size_mm / 2 + kDefectMatchMarginMm && distance < best_distance) {
          best = i;
          best_distance = distance;
        }
      }
      if (!best) {
        false_positives.push_back({{"defect", d.id}, {"centroid_mm", point_json(d.centroid_in_part)}});
        continue;
      }
      planted_found[*best] = true;
      best_error[*best] = std::min(best_error[*best], best_distance);
      matches.push_back({{"defect", d.id}, {"planted", in.truth->defects[*best].id}, {"localisation_error_mm", best_distance}});
    }
    std::vector<double> localisation;
    for (double e : best_error) {
      if (std::isfinite(e)) localisation.push_back(e);
    }
    for (json& m : matches) {
      for (std::size_t i = 0; i < in.truth->defects.size(); ++i) {
        if (m["planted"] == in.truth->defects[i].id) m["fragment"] = m["localisation_error_mm"].get<double>() > best_error[i];
      }
    }
    json missed = json::array();
    json beyond = json::array();
    int expected = 0, found = 0;
    for (std::size_t i = 0; i < in.truth->defects.size(); ++i) {
      const auto& p = in.truth->defects[i];
      if (p.depth_mm > detectable) {
        beyond.push_back({{"planted", p.id}, {"depth_mm", p.depth_mm}, {"found", static_cast<bool>(planted_found[i])}});
        continue;
      }
      ++expected;
      if (planted_found[i]) {
        ++found;
      } else {
        missed.push_back({{"planted", p.id}, {"depth_mm", p.depth_mm}, {"size_mm", p.size_mm}});
      }
    }
    truth["matches"] = std::move(matches);
    truth["missed"] = std::move(missed);
    truth["beyond_detectable_depth"] = std::move(beyond);
    truth["false_positives"] = std::move(false_positives);
    truth["planted_expected"] = expected;
    truth["planted_found"] = found;
    truth["localisation_error_mm"] = statistics(localisation);
    truth["pose_error_mm"] = statistics(truth_error);
    truth["robot_pose_error_mm"] = statistics(robot_truth_error);
    report["truth"] = std::move(truth);
  }
  return report;
}

}  // namespace thermocell::controller
