#include "sim/truth/grader.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>
#include <sstream>

#include "config/part_mesh.hpp"
#include "reconstruction/model/figure_summary.hpp"
#include "sim/scene/scene_geometry.hpp"
#include "sim/truth/defect_match.hpp"

namespace thermocell::sim {
namespace {

using nlohmann::json;


const json& member(const json& object, const char* key, const std::string& where) {
  if (!object.is_object() || !object.contains(key)) throw GradeError("report: " + where + " has no '" + key + "'");
  return object[key];
}

double number(const json& object, const char* key, const std::string& where) {
  const json& v = member(object, key, where);
  if (!v.is_number()) throw GradeError("report: " + where + "." + key + " is not a number");
  return v.get<double>();
}

Eigen::Vector3d point(const json& v, const std::string& where) {
  if (!v.is_array() || v.size() != 3 || !v[0].is_number() || !v[1].is_number() || !v[2].is_number()) {
    throw GradeError("report: " + where + " is not a point [x, y, z]");
  }
  return {v[0].get<double>(), v[1].get<double>(), v[2].get<double>()};
}

// A field's figure `key`.`stat` (mean_mm, max_mm), where the field has it.
std::optional<double> field_figure(const json& field, const char* key, const char* stat) {
  if (!field.is_object() || !field.contains(key) || !field[key].is_object() || !field[key].contains(stat) ||
      !field[key][stat].is_number()) {
    return std::nullopt;
  }
  return field[key][stat].get<double>();
}

// The mean of `key` in each field, where the report has it.
std::vector<double> field_figures(const json& fields, const char* key) {
  std::vector<double> out;
  if (!fields.is_array()) return out;
  for (const json& f : fields) {
    if (const auto mean = field_figure(f, key, "mean_mm")) out.push_back(*mean);
  }
  return out;
}

}  // namespace

double robot_error_bound_mm(const config::RobotErrorModel& m) {
  return m.position_error_max_mm + m.warm_up_drift_mm + m.thermal_drift_mm_per_h * 1.0 +
         kRobotLeverMm * std::tan(m.orientation_error_deg * std::numbers::pi / 180);
}

namespace {

// The report's defects, each with its entry in `entries`.
std::vector<FoundDefect> reported_defects(const json& report, std::vector<const json*>& entries) {
  std::vector<FoundDefect> found;
  const json& defects = member(report, "defects", "the report");
  if (!defects.is_array()) throw GradeError("report: defects is not a list");
  for (std::size_t i = 0; i < defects.size(); ++i) {
    const std::string where = "defects[" + std::to_string(i) + "]";
    const json& d = defects[i];
    const json& id = member(d, "id", where);
    if (!id.is_number_integer()) throw GradeError("report: " + where + ".id is not an integer");
    found.push_back({id.get<int>(), point(member(d, "centroid_mm", where), where + ".centroid_mm")});
    entries.push_back(&d);
  }
  return found;
}

// What the report claims of each planted defect: its kind's deepest detectable
// depth, and whether the defect lies where the claim says its kind shows.
struct Claims {
  std::vector<double> detectable;
  std::vector<bool> claimed;
  const json* ranges = nullptr;  // claims.detectable_depth_ranges_mm, in reports that have it
  // What says a planted defect is expected: the report's POD capability when its
  // plan has a study, else the 1D model's prediction.
  std::string basis = "model_prediction";
  std::vector<std::optional<double>> a90_95;  // per planted defect, its band's (POD basis)
};

// With a POD study, a planted defect is expected when it is at least its band's
// a90/95 (hit/miss) across; a band without one expects nothing.
void read_capability(const config::SceneConfig& scene, const json& report, Claims& c) {
  const json& capability = report.contains("capability") ? report["capability"] : json();
  if (!capability.is_object() || capability.value("source", "") != "pod_study") return;
  const json& bands = member(capability, "bands", "capability");
  if (!bands.is_array()) throw GradeError("report: capability.bands is not a list");
  c.basis = "pod_study";
  for (std::size_t i = 0; i < scene.defects.size(); ++i) {
    const config::PlantedDefect& d = scene.defects[i];
    std::optional<double> bound;
    for (std::size_t b = 0; b < bands.size(); ++b) {
      const std::string where = "capability.bands[" + std::to_string(b) + "]";
      const json& band = bands[b];
      const json& depth = member(band, "depth_mm", where);
      if (!depth.is_array() || depth.size() != 2 || !depth[0].is_number() || !depth[1].is_number()) {
        throw GradeError("report: " + where + ".depth_mm is not [from, to] in mm");
      }
      if (band.value("kind", "") != config::to_string(d.kind) || d.depth_mm < depth[0].get<double>() ||
          d.depth_mm >= depth[1].get<double>()) {
        continue;
      }
      const json& a = member(band, "a90_95_mm", where);
      if (a.is_number()) bound = a.get<double>();
    }
    c.a90_95.push_back(bound);
    c.claimed[i] = bound && d.size_mm >= *bound;
  }
}

Claims read_claims(const config::SceneConfig& scene, const json& report) {
  const json& claims = member(report, "claims", "the report");
  const json& depth_claims = member(claims, "detectable_depth_mm", "claims");
  // A planted defect is expected where the claim says its kind shows: within one
  // of the kind's depth ranges, or, in a report without ranges, down to the
  // deepest detectable depth.
  Claims c;
  const json* range_claims = c.ranges = claims.contains("detectable_depth_ranges_mm") ? &claims["detectable_depth_ranges_mm"] : nullptr;
  std::vector<double>& detectable = c.detectable;
  std::vector<bool>& claimed = c.claimed;
  for (const config::PlantedDefect& d : scene.defects) {
    const std::string kind(config::to_string(d.kind));
    detectable.push_back(number(depth_claims, kind.c_str(), "claims.detectable_depth_mm"));
    if (range_claims == nullptr) {
      claimed.push_back(d.depth_mm <= detectable.back());
      continue;
    }
    const std::string where = "claims.detectable_depth_ranges_mm." + kind;
    const json& ranges = member(*range_claims, kind.c_str(), "claims.detectable_depth_ranges_mm");
    if (!ranges.is_array()) throw GradeError("report: " + where + " is not a list");
    bool inside = false;
    for (const json& r : ranges) {
      if (!r.is_array() || r.size() != 2 || !r[0].is_number() || !r[1].is_number()) {
        throw GradeError("report: " + where + " holds a range that is not [from, to] in mm");
      }
      inside = inside || (d.depth_mm >= r[0].get<double>() && d.depth_mm <= r[1].get<double>());
    }
    claimed.push_back(inside);
  }
  read_capability(scene, report, c);
  return c;
}

// The fields' poses against the scene's truth: the accuracy budget and the robot
// against its own error model.
void grade_poses(const config::SceneConfig& scene, const json& report, json& grade) {
  const json& fields = report.contains("fields") ? report["fields"] : json();
  // The accuracy budget: fields whose true mapping error (its largest over the
  // reference points) stayed within the report's 95 % prediction.
  int budgeted = 0, within = 0;
  if (fields.is_array()) {
    for (const json& f : fields) {
      if (!f.is_object() || !f.contains("predicted_error_95_mm") || !f["predicted_error_95_mm"].is_number()) continue;
      const auto error = field_figure(f, "pose_error_mm", "max_mm");
      if (!error) continue;
      ++budgeted;
      within += *error <= f["predicted_error_95_mm"].get<double>() ? 1 : 0;
    }
  }
  grade["accuracy_budget"] = {{"fields", budgeted}, {"within_95_prediction", within},
                              {"fraction", budgeted > 0 ? json(static_cast<double>(within) / budgeted) : json(nullptr)}};
  // The robot against its own model: the fields whose pose came from the robot,
  // and the robot's reported pose in every field, within the largest error the
  // scene's robot model can make at the part.
  const double robot_bound = robot_error_bound_mm(scene.robot_error);
  int robot_method = 0, robot_method_within = 0, robot_pose = 0, robot_pose_within = 0;
  if (fields.is_array()) {
    for (const json& f : fields) {
      if (f.is_object() && f.value("pose_method", "") == "robot") {
        if (const auto e = field_figure(f, "pose_error_mm", "max_mm")) {
          ++robot_method;
          robot_method_within += *e <= robot_bound ? 1 : 0;
        }
      }
      if (const auto e = field_figure(f, "robot_pose_error_mm", "max_mm")) {
        ++robot_pose;
        robot_pose_within += *e <= robot_bound ? 1 : 0;
      }
    }
  }
  grade["robot_error"] = {{"bound_mm", robot_bound},
                          {"robot_method_fields", robot_method},
                          {"robot_method_within_bound", robot_method_within},
                          {"robot_pose_fields", robot_pose},
                          {"robot_pose_within_bound", robot_pose_within}};
  grade["pose_error_mm"] = summary_statistics(field_figures(fields, "pose_error_mm"));
  grade["robot_pose_error_mm"] = summary_statistics(field_figures(fields, "robot_pose_error_mm"));
}

}  // namespace

json grade_report(const config::SceneConfig& scene, const json& report) {
  const Claims claims = read_claims(scene, report);
  const std::vector<double>& detectable = claims.detectable;
  const json* range_claims = claims.ranges;
  std::vector<const json*> found_json;
  const std::vector<FoundDefect> found = reported_defects(report, found_json);

  const std::vector<PlacedDefect> placed = place_defects(scene, config::build_part_mesh(scene.part));
  std::vector<Eigen::Vector3d> centres;
  for (const PlacedDefect& p : placed) centres.push_back(p.nominal);
  const DefectGrade g = match_defects(found, scene.defects, centres, claims.claimed);

  json grade;
  grade["scene"] = scene.name;
  grade["expected_by"] = claims.basis;
  json matches = json::array(), depths = json::array();
  std::vector<double> depth_errors;
  std::vector<double> wide_errors;  // of defects the report calls wide enough for its depth model
  int depth_graded = 0, depth_within = 0, wide_graded = 0, wide_within = 0;
  for (const DefectMatch& m : g.matches) {
    const config::PlantedDefect& p = scene.defects[m.planted];
    json match = {{"defect", m.found}, {"planted", p.id}, {"localisation_error_mm", m.error_mm}, {"fragment", m.fragment}};
    const auto it = std::find_if(found.begin(), found.end(), [&](const FoundDefect& f) { return f.id == m.found; });
    const json& d = *found_json[static_cast<std::size_t>(it - found.begin())];
    // A depth is graded where its contrast reaches 5 sigma at two frequencies or
    // more, where the depth model claims its bound, as the report counts them (older
    // reports: where it says constrained). A depth the report calls outside its
    // depth model's domain (a defect too narrow) is graded too, and counted apart.
    const json& e = d.contains("depth_estimate") ? d["depth_estimate"] : json();
    const bool strong = e.is_object() && (e.contains("frequencies_above_5_sigma")
                                              ? e["frequencies_above_5_sigma"].is_number() && e["frequencies_above_5_sigma"].get<int>() >= 2
                                              : e.value("constrained", false));
    if (!m.fragment && strong && e.contains("depth_mm") && e["depth_mm"].is_number()) {
      const double estimate = e["depth_mm"].get<double>();
      const double error = estimate - p.depth_mm;
      // The depth bound: 25 % of the true depth or 0.3 mm, whichever is larger.
      const bool within = std::abs(error) <= std::max(0.25 * p.depth_mm, 0.3);
      const bool wide = e.value("wide_enough", true);
      match["depth_mm"] = estimate;
      match["depth_error_mm"] = error;
      match["depth_within_bound"] = within;
      match["depth_in_model_domain"] = wide;
      depth_errors.push_back(std::abs(error));
      ++depth_graded;
      depth_within += within ? 1 : 0;
      if (wide) {
        wide_errors.push_back(std::abs(error));
        ++wide_graded;
        wide_within += within ? 1 : 0;
      }
    }
    matches.push_back(std::move(match));
  }
  json detectable_json = json::object();
  for (std::size_t i = 0; i < scene.defects.size(); ++i) detectable_json[scene.defects[i].id] = detectable[i];
  json false_positives = json::array();
  for (const FoundDefect& d : g.false_positives) {
    false_positives.push_back({{"defect", d.id}, {"centroid_mm", {d.centroid_in_part.x(), d.centroid_in_part.y(), d.centroid_in_part.z()}}});
  }
  json missed = json::array();
  for (const std::size_t i : g.missed) {
    const auto& p = scene.defects[i];
    missed.push_back({{"planted", p.id}, {"kind", config::to_string(p.kind)}, {"depth_mm", p.depth_mm}, {"size_mm", p.size_mm}});
  }
  json beyond = json::array();
  for (const std::size_t i : g.beyond) {
    const auto& p = scene.defects[i];
    json entry = {{"planted", p.id}, {"kind", config::to_string(p.kind)}, {"depth_mm", p.depth_mm},
                  {"detectable_depth_mm", detectable[i]}, {"found", static_cast<bool>(g.planted_found[i])}};
    if (range_claims != nullptr) entry["shows_at_mm"] = (*range_claims)[std::string(config::to_string(p.kind))];
    if (claims.basis == "pod_study") {
      entry["size_mm"] = p.size_mm;
      entry["a90_95_mm"] = claims.a90_95[i] ? json(*claims.a90_95[i]) : json(nullptr);
    }
    beyond.push_back(std::move(entry));
  }
  // The planted centres the grade used, for whoever checks the grader.
  json truth_points = json::object();
  for (std::size_t i = 0; i < placed.size(); ++i) {
    truth_points[scene.defects[i].id] = {placed[i].nominal.x(), placed[i].nominal.y(), placed[i].nominal.z()};
  }
  grade["detectable_depth_mm"] = std::move(detectable_json);
  grade["planted_centres_mm"] = std::move(truth_points);
  grade["matches"] = std::move(matches);
  grade["missed"] = std::move(missed);
  grade["beyond_detectable_depth"] = std::move(beyond);
  grade["false_positives"] = std::move(false_positives);
  grade["planted_expected"] = g.expected;
  grade["planted_found"] = g.found;
  grade["localisation_error_mm"] = summary_statistics(g.localisation_mm);
  grade["depth_error_mm"] = summary_statistics(depth_errors);
  grade["depth_graded"] = depth_graded;
  grade["depth_within_bound"] = depth_within;
  grade["depth_in_model_domain"] = {{"graded", wide_graded}, {"within_bound", wide_within},
                                 {"error_mm", summary_statistics(wide_errors)}};
  grade_poses(scene, report, grade);
  return grade;
}

std::string grade_json_lines(const json& grade) {
  std::ostringstream out;
  const auto line = [&](const char* metric, const json& value, const char* unit) {
    if (value.is_null()) return;
    out << json{{"bench", "dryrun"}, {"case", grade.value("scene", "")}, {"metric", "graded_" + std::string(metric)},
                {"value", value}, {"unit", unit}}.dump()
        << "\n";
  };
  const auto stat = [](const json& s, const char* key) { return s.is_object() ? s[key] : json(nullptr); };
  line("planted_expected", grade["planted_expected"], "defects");
  line("planted_found", grade["planted_found"], "defects");
  line("false_positives", grade["false_positives"].size(), "defects");
  line("localisation_error_mm_mean", stat(grade["localisation_error_mm"], "mean"), "mm");
  line("localisation_error_mm_max", stat(grade["localisation_error_mm"], "max"), "mm");
  line("depth_within_bound", grade["depth_within_bound"], "defects");
  line("depth_graded", grade["depth_graded"], "defects");
  line("depth_error_mm_max", stat(grade["depth_error_mm"], "max"), "mm");
  const json& wide = grade["depth_in_model_domain"];
  line("depth_in_model_domain_within_bound", wide["within_bound"], "defects");
  line("depth_in_model_domain_graded", wide["graded"], "defects");
  line("depth_in_model_domain_error_mm_max", stat(wide["error_mm"], "max"), "mm");
  line("fields_within_95_prediction", grade["accuracy_budget"]["fraction"], "fraction");
  line("pose_error_mm_mean", stat(grade["pose_error_mm"], "mean"), "mm");
  line("pose_error_mm_max", stat(grade["pose_error_mm"], "max"), "mm");
  line("robot_pose_error_mm_mean", stat(grade["robot_pose_error_mm"], "mean"), "mm");
  const json& robot = grade["robot_error"];
  line("robot_error_bound_mm", robot["bound_mm"], "mm");
  if (robot["robot_method_fields"].get<int>() > 0) line("robot_method_fields_within_bound", robot["robot_method_within_bound"], "fields");
  line("robot_pose_fields_within_bound", robot["robot_pose_within_bound"], "fields");
  line("robot_pose_fields", robot["robot_pose_fields"], "fields");
  return out.str();
}

}  // namespace thermocell::sim
