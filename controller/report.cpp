#include "controller/report.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>

#include "controller/job_store.hpp"
#include "reconstruction/pipeline/field_io.hpp"
#include "sequencer/job_event.hpp"
#include "reconstruction/model/figure_summary.hpp"
#include "reconstruction/model/thermal.hpp"
#include "sim/truth/grader.hpp"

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


}  // namespace

json detectability_claims(const config::PlanConfig& plan, const ReconstructionSummary& r) {
  // The layers' frequencies and thresholds; without a model (no field measured),
  // the plan's frequencies at the detector's floor.
  std::vector<double> frequencies, thresholds;
  for (std::size_t i = 0; i < r.layers.size(); ++i) {
    frequencies.push_back(r.layers[i].frequency_hz);
    thresholds.push_back(i < r.layer_threshold_rad.size() ? r.layer_threshold_rad[i] : DefectOptions{}.min_contrast_rad);
  }
  if (frequencies.empty()) {
    for (const auto& step : plan.lockin) {
      frequencies.push_back(step.frequency_hz);
      thresholds.push_back(DefectOptions{}.min_contrast_rad);
    }
  }
  const double lowest = frequencies.empty() ? 0 : *std::min_element(frequencies.begin(), frequencies.end());
  json claims = {{"model", "layered 1D thermal waves (thermal quadrupoles), wide inserts; depths with the lateral heat flow "
                           "at a finite defect's centre, to first order"},
                 {"detectable_min_diameter_to_depth", kWideInsertDiameterToDepth},
                 {"depth_min_diameter_to_depth", kMinDiameterToDepth}};
  json per_layer = json::array();
  for (std::size_t i = 0; i < frequencies.size(); ++i) {
    per_layer.push_back({{"frequency_hz", frequencies[i]}, {"threshold_rad", thresholds[i]}});
  }
  claims["thresholds"] = std::move(per_layer);
  json depths = json::object(), ranges = json::object();
  if (lowest > 0 && plan.diffusivity_mm2_s > 0) {
    const double thickness = thickness_or_thick_mm(plan.thickness_mm, plan.diffusivity_mm2_s, lowest);
    const Laminate laminate{thickness, plan.conductivity_w_mk, plan.diffusivity_mm2_s};
    for (const InsertKind& k : reference_inserts()) {
      json shown = json::array();
      for (const DepthRange& range : detectable_depth_ranges_mm(laminate, k, frequencies, thresholds)) {
        shown.push_back({range.from_mm, range.to_mm});
      }
      depths[std::string(k.name)] = shown.empty() ? 0.0 : shown.back()[1].get<double>();
      ranges[std::string(k.name)] = std::move(shown);
    }
  }
  // The deepest, and where a plan's frequencies leave a blind band, the ranges.
  claims["detectable_depth_mm"] = std::move(depths);
  claims["detectable_depth_ranges_mm"] = std::move(ranges);
  return claims;
}

json detection_capability(const config::PlanConfig& plan) {
  if (!plan.pod) {
    return {{"source", "none"},
            {"statement",
             "No POD study names this plan (its pod: key): this report states no detection capability. The "
             "model prediction is no capability: it has no sample, confidence bound or false-call rate."}};
  }
  const config::PodCapability& c = *plan.pod;
  json bands = json::array();
  for (const config::PodBand& b : c.bands) {
    json plots = json::array();
    for (const auto& p : b.plots) plots.push_back(p.string());
    bands.push_back({{"kind", b.kind},
                     {"depth_mm", {b.depth_from_mm, b.depth_to_mm}},
                     {"n", b.n},
                     {"a90_mm", b.a90_mm ? json(*b.a90_mm) : json(nullptr)},
                     {"a90_95_mm", b.a90_95_mm ? json(*b.a90_95_mm) : json(nullptr)},
                     {"a90_95_method", b.method},
                     {"ahat_a90_95_mm", b.ahat_a90_95_mm ? json(*b.ahat_a90_95_mm) : json(nullptr)},
                     {"problem", b.problem},
                     {"plots", std::move(plots)}});
  }
  return {{"source", "pod_study"},
          {"method",
           "MIL-HDBK-1823A: hit/miss logit in ln a with likelihood-ratio bounds (the cell's whole detection rule); "
           "a-hat vs a with censoring and Wald bounds (its threshold alone)"},
          {"file", c.file.string()},
          {"date", c.date},
          {"seed", c.seed},
          {"scene", c.scene},
          {"inserts_per_kind", c.inserts_per_kind},
          {"false_calls_per_m2", c.false_calls_per_m2},
          {"sound_area_m2", c.sound_area_m2},
          {"bands", std::move(bands)}};
}

namespace {

// Timings and lock-in figures from the journal (daemon clock, seconds).
struct JournalFigures {
  std::map<int, FieldTimes> fields;
  json remeasured = json::array();  // {field, reason}: a measurement that did not count
  std::string order;
  double first = std::numeric_limits<double>::quiet_NaN();
  double last = std::numeric_limits<double>::quiet_NaN();
};

JournalFigures read_journal(const std::vector<json>& journal) {
  using sequencer::JobEventKind;
  JournalFigures j;
  int measuring = 0;  // the field started and not yet complete or void
  for (const json& record : journal) {
    const std::string event = record.value("event", "");
    const double t = record.value("t", 0.0);
    const int field = record.contains("field") && record["field"].is_number_integer() ? record["field"].get<int>() : 0;
    const std::optional<Fault> fault = record.contains("fault") ? fault_from_json(record["fault"]) : std::nullopt;
    const std::string why = fault ? fault->to_string() : record.value("detail", "");
    if (event == "field_complete") {
      j.fields[field].complete = t;
      j.fields[field].summary = record;
      j.last = t;
      measuring = 0;
      continue;
    }
    const auto kind = sequencer::job_event_kind_from_string(event);
    if (!kind) continue;
    switch (*kind) {
      case JobEventKind::Started:
      case JobEventKind::Resumed: j.first = std::isnan(j.first) ? t : j.first; break;
      case JobEventKind::Order: j.order = record.value("detail", ""); break;
      case JobEventKind::FieldStarted:
        measuring = field;
        j.fields[measuring].started = t;
        break;
      case JobEventKind::FieldVoid:
        if (measuring != 0) j.remeasured.push_back({{"field", measuring}, {"reason", why}});
        measuring = 0;
        break;
      case JobEventKind::Aborting:
      case JobEventKind::Storage:
        if (measuring != 0) j.remeasured.push_back({{"field", measuring}, {"reason", "the job stopped during it: " + why}});
        measuring = 0;
        break;
      case JobEventKind::Aborted:
      case JobEventKind::Complete: break;
    }
  }
  return j;
}

// The figures collected over the fields, for the job's summaries.
struct FieldFigures {
  std::vector<double> pnp_rms, est_error, disagreement, seconds;
  std::uint64_t frames_lost = 0;
  std::map<double, std::vector<double>> phase_offsets;
};

// The 95 % radius of a two-dimensional Gaussian error whose variance (both axes
// together) is 1: sqrt(-2 ln 0.05) / sqrt(2).
constexpr double kRadius95PerSigma = 1.731;

// `reference_error_mm`: the reference points' own error (the projector's alignment
// residual), added in quadrature to the pose covariance's mapping error.
json field_json(const FieldReconstruction& f, const JournalFigures& journal, FieldFigures& figures,
                double reference_error_mm) {
  json o = {{"field", f.field_id}, {"reconstructed", f.ok}, {"pose_method", std::string(to_string(f.method))},
            {"spots_found", f.spots_found}, {"spots", f.spots_total}, {"visible_vertices", f.visible_vertices},
            {"unmodulated_pixels", f.unmodulated_pixels}, {"reconstruction_s", f.seconds}};
  if (!f.problem.empty()) o["problem"] = f.problem;
  for (const auto& [frequency, offset] : f.phase_offset_rad) {
    o["phase_offset_rad"][frequency_name(frequency)] = offset;
    figures.phase_offsets[frequency].push_back(offset);
  }
  if (f.pnp && f.pnp->ok) {
    o["pnp"] = {{"solver", std::string(to_string(f.pnp->method))}, {"rms_px", f.pnp->rms_px},
                {"est_error_mm", f.pnp->est_error_mm}, {"outliers", f.pnp->outliers.size()},
                {"coplanarity_ratio", f.pnp->coplanarity.singular_value_ratio}};
    // The accuracy budget: what this field's mapping error should stay within, 19
    // times in 20, from the spots' scatter and the projector's stated residual.
    if (f.method != PoseMethod::Robot) {
      o["predicted_error_95_mm"] = kRadius95PerSigma * std::hypot(f.pnp->est_error_mm, reference_error_mm);
    }
    figures.pnp_rms.push_back(f.pnp->rms_px);
    figures.est_error.push_back(f.pnp->est_error_mm);
  }
  if (f.robot_vs_pnp) {
    o["robot_vs_pnp"] = to_json(*f.robot_vs_pnp);
    figures.disagreement.push_back(f.robot_vs_pnp->mean_mm);
  }
  if (f.error_vs_truth) {
    o["pose_error_mm"] = to_json(*f.error_vs_truth);
    o["robot_pose_error_mm"] = to_json(*f.robot_vs_truth);
  }
  const auto t = journal.fields.find(f.field_id);
  if (t != journal.fields.end()) {
    const double seconds = t->second.complete - t->second.started;
    if (std::isfinite(seconds)) {
      o["measured_s"] = seconds;
      figures.seconds.push_back(seconds);
    }
    if (t->second.summary.contains("lockin")) {
      o["lockin"] = t->second.summary["lockin"];
      for (const auto& l : t->second.summary["lockin"]) figures.frames_lost += l.value("frames_lost", std::uint64_t{0});
    }
  }
  return o;
}

// A defect narrower than the lateral model's domain keeps its estimate, marked not
// wide enough.
json depth_estimate_json(const std::optional<DepthEstimate>& e, const Defect& d) {
  if (!e) return nullptr;
  json contrasts = json::array();
  for (double c : d.core_contrast_rad) contrasts.push_back(std::isfinite(c) ? json(c) : json(nullptr));
  return {{"depth_mm", e->depth_mm},
          {"uncertainty_mm", e->uncertainty_mm},
          {"kind", std::string(e->kind)},
          {"diameter_mm", e->diameter_mm > 0 ? json(e->diameter_mm) : json(nullptr)},
          {"frequencies_above_5_sigma", e->frequencies_above_5_sigma},
          {"wide_enough", e->wide_enough},
          {"constrained", e->constrained},
          {"chi2", e->chi2},
          {"core_contrast_rad", std::move(contrasts)}};
}

json defects_json(const ReconstructionSummary& r) {
  json defects = json::array();
  for (std::size_t i = 0; i < r.defects.size(); ++i) {
    const Defect& d = r.defects[i];
    json outline = json::array();
    for (const Eigen::Vector3d& p : d.outline_in_part) outline.push_back(point_json(p));
    json drawn_by = nullptr;
    if (i < r.outline_reach.size()) {
      const ReconstructionSummary::OutlineReach& reach = r.outline_reach[i];
      drawn_by = reach.projector.empty() ? json{{"projector", nullptr}, {"problem", reach.problem}}
                                         : json{{"projector", reach.projector}};
    }
    defects.push_back({{"id", d.id},
                       {"centroid_mm", point_json(d.centroid_in_part)},
                       {"area_mm2", d.area_mm2},
                       {"equivalent_diameter_mm", d.equivalent_diameter_mm},
                       {"outline_diameter_mm", d.outline_diameter_mm},
                       {"depth_mm", d.depth_mm},
                       {"depth_class", depth_class(d.depth_layer, r.layers.size())},
                       {"phase_contrast_rad", d.contrast_rad},
                       {"layers", d.layers},
                       {"fields", d.fields},
                       {"depth_estimate", depth_estimate_json(i < r.depths.size() ? r.depths[i] : std::nullopt, d)},
                       {"outline_mm", outline},
                       {"outline_projector", drawn_by}});
  }
  return defects;
}

}  // namespace

json build_report(const ReportInputs& in) {
  const config::PlanConfig& plan = *in.plan;
  const ReconstructionSummary& r = *in.reconstruction;
  json report;
  report["format"] = "thermocell-report-v1";
  report["plan"] = {{"name", plan.name}, {"pose_method", std::string(to_string(plan.pose_method))},
                    {"fields", plan.fields.size()}, {"field_order", std::string(config::to_string(plan.field_order))}};
  // The settings the job ran with, for the inspection report.
  json lockin = json::array();
  for (const auto& step : plan.lockin) {
    lockin.push_back({{"frequency_hz", step.frequency_hz}, {"transient_periods", step.transient_periods},
                      {"measurement_periods", step.measurement_periods}, {"frame_rate_hz", step.frame_rate_hz}});
  }
  report["plan"]["lockin"] = std::move(lockin);
  report["plan"]["excitation"] = {{"amplitude_pct", plan.excitation.amplitude_pct}, {"offset_pct", plan.excitation.offset_pct}};
  report["plan"]["part"] = {{"kind", std::string(config::to_string(plan.part.kind))}, {"file", plan.part.mesh_file.string()}};
  report["plan"]["material"] = plan.material;
  report["plan"]["diffusivity_mm2_s"] = plan.diffusivity_mm2_s;
  report["plan"]["thickness_mm"] = plan.thickness_mm;
  const JournalFigures journal = read_journal(in.journal);
  report["order"] = journal.order;
  // Fields whose measurement did not count and were measured again (or are to be,
  // at a resume), with why: what the examiner must know of the job's history.
  report["remeasured"] = journal.remeasured;
  if (!in.setup.is_null()) report["setup"] = in.setup;

  FieldFigures figures;
  json fields = json::array();
  const json& projector = in.devices.contains("projector") ? in.devices["projector"] : json();
  const double reference_error = projector.is_object() && projector.contains("alignment_residual_mm") &&
                                         projector["alignment_residual_mm"].is_number()
                                     ? projector["alignment_residual_mm"].get<double>()
                                     : 0;
  for (const FieldReconstruction& f : r.fields) fields.push_back(field_json(f, journal, figures, reference_error));
  report["fields"] = std::move(fields);
  report["poses"] = {{"pnp_rms_px", summary_statistics(figures.pnp_rms)},
                     {"pnp_est_error_mm", summary_statistics(figures.est_error)},
                     {"robot_vs_pnp_mm", summary_statistics(figures.disagreement)}};
  report["defects"] = defects_json(r);
  json layers = json::array();
  for (std::size_t i = 0; i < r.layers.size(); ++i) {
    json layer = {{"frequency_hz", r.layers[i].frequency_hz}, {"depth_mm", r.layers[i].depth_mm}};
    if (i < r.legends.size()) {
      const LayerLegend& g = r.legends[i];
      // The colour map's range and the stitching's evenness: a seam step
      // near the neighbour step is no seam at all.
      layer["colour_map"] = {{"quantity", "phase contrast against the local background"}, {"unit", "deg"},
                             {"min", -g.range_deg}, {"max", g.range_deg}, {"noise_deg", g.noise_deg},
                             {"seam_step_deg", g.seam_step_deg}, {"neighbour_step_deg", g.neighbour_step_deg},
                             {"border_edges", g.border_edges}};
    }
    layers.push_back(std::move(layer));
  }
  report["layers"] = std::move(layers);
  report["coverage"] = {{"vertices", r.coverage.vertices}, {"unseen_vertices", r.coverage.unseen_vertices},
                        {"area_mm2", r.coverage.area_mm2}, {"seen_fraction", r.coverage.seen_fraction()}};
  json files = json::array();
  for (const auto& f : r.files) files.push_back(f.filename().string());
  report["model_files"] = std::move(files);
  const double measured = journal.last - journal.first;
  report["timings"] = {{"measurement_s", std::isfinite(measured) ? json(measured) : json(nullptr)},
                       {"field_s", summary_statistics(figures.seconds)},
                       {"model_build_s", r.finish_seconds},
                       {"wall_s", in.wall_seconds}};
  report["devices"] = in.devices;
  report["devices"]["frames_lost"] = figures.frames_lost;
  // The spread of the fields' sound-area phase at one frequency: the lamps' phase
  // reference error (and any drift of the lamp lag) over the job.
  for (const auto& [frequency, offsets] : figures.phase_offsets) {
    double mean = 0, square = 0;
    for (double o : offsets) mean += o / static_cast<double>(offsets.size());
    for (double o : offsets) square += (o - mean) * (o - mean) / static_cast<double>(offsets.size());
    report["devices"]["lamps"]["phase_reference_spread_mrad"][frequency_name(frequency)] = 1000 * std::sqrt(square);
  }
  report["capability"] = detection_capability(plan);
  report["claims"] = detectability_claims(plan, r);
  // Dry runs: the grade the outside grader gives this report (sim/truth/grader.hpp),
  // for the operator's summary; tests and tools/bench grade report.json themselves.
  if (in.truth != nullptr) report["truth"] = sim::grade_report(*in.truth, report);
  return report;
}

}  // namespace thermocell::controller
