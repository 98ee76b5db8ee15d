#include "controller/verification.hpp"

#include <Eigen/Core>
#include <fmt/format.h>

#include <limits>

#include "core/error.hpp"

namespace thermocell::controller {
namespace {

using nlohmann::json;

struct Reported {
  int id = 0;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  std::optional<double> depth_mm;
};

std::vector<Reported> reported_defects(const json& report) {
  if (!report.is_object() || !report.contains("defects") || !report["defects"].is_array()) {
    throw Error("verification: the report has no defects list");
  }
  std::vector<Reported> out;
  for (std::size_t i = 0; i < report["defects"].size(); ++i) {
    const json& d = report["defects"][i];
    const std::string where = fmt::format("report defects[{}]", i);
    if (!d.is_object() || !d.contains("id") || !d["id"].is_number_integer()) throw Error(where + ": no integer id");
    const json& c = d.contains("centroid_mm") ? d["centroid_mm"] : json();
    if (!c.is_array() || c.size() != 3 || !c[0].is_number() || !c[1].is_number() || !c[2].is_number()) {
      throw Error(where + ".centroid_mm: not [x, y, z] in mm");
    }
    Reported r{d["id"].get<int>(), {c[0].get<double>(), c[1].get<double>(), c[2].get<double>()}, std::nullopt};
    if (d.contains("depth_estimate") && d["depth_estimate"].is_object() && d["depth_estimate"].contains("depth_mm") &&
        d["depth_estimate"]["depth_mm"].is_number()) {
      r.depth_mm = d["depth_estimate"]["depth_mm"].get<double>();
    }
    out.push_back(r);
  }
  return out;
}

}  // namespace

Verdict verify(const config::StandardCertificate& standard, const json& report, const std::string& date) {
  Verdict v;
  v.standard = standard.id;
  v.date = date;
  const std::vector<Reported> reported = reported_defects(report);
  std::vector<char> used(reported.size(), 0);
  const config::StandardTolerances& t = standard.tolerances;
  for (const config::PlantedDefect& insert : standard.inserts) {
    InsertVerdict iv;
    iv.id = insert.id;
    // The nearest report defect within reach that no insert took yet.
    double best = std::numeric_limits<double>::infinity();
    std::size_t which = reported.size();
    for (std::size_t k = 0; k < reported.size(); ++k) {
      const double d = (reported[k].centroid - insert.center_in_part).norm();
      if (!used[k] && d <= insert.size_mm / 2 + t.position_mm && d < best) {
        best = d;
        which = k;
      }
    }
    if (which == reported.size()) {
      iv.problem =
          fmt::format("not found ({} {} mm at {} mm)", config::to_string(insert.kind), insert.size_mm, insert.depth_mm);
    } else {
      used[which] = 1;
      iv.found = true;
      iv.defect = reported[which].id;
      iv.position_error_mm = best;
      iv.depth_mm = reported[which].depth_mm;
      if (best > t.position_mm) {
        iv.problem = fmt::format("found {:.2f} mm from its certified centre (tolerance {} mm)", best, t.position_mm);
      } else if (!iv.depth_mm) {
        iv.problem = "found, but without a depth estimate";
      } else if (std::abs(*iv.depth_mm - insert.depth_mm) > t.depth_bound_mm(insert.depth_mm)) {
        iv.problem = fmt::format("depth {:.2f} mm where the certificate has {} mm (tolerance {:.2f} mm)", *iv.depth_mm,
                                 insert.depth_mm, t.depth_bound_mm(insert.depth_mm));
      }
    }
    iv.pass = iv.problem.empty();
    if (!iv.pass) v.problems.push_back("insert " + iv.id + ": " + iv.problem);
    v.inserts.push_back(iv);
  }
  for (std::size_t k = 0; k < reported.size(); ++k) {
    if (used[k]) continue;
    v.false_calls.push_back(reported[k].id);
    v.problems.push_back(fmt::format("defect #{} matches no certified insert (a false call)", reported[k].id));
  }
  // ISO dates compare as text.
  if (date > standard.expiry) v.problems.push_back("the certificate " + standard.id + " expired on " + standard.expiry);
  if (date < standard.date)
    v.problems.push_back("the certificate " + standard.id + " is dated after the job (" + standard.date + ")");
  v.pass = v.problems.empty();
  return v;
}

json to_json(const Verdict& v) {
  json inserts = json::array();
  for (const InsertVerdict& i : v.inserts) {
    json entry = {{"id", i.id}, {"found", i.found}, {"pass", i.pass}};
    if (i.found) {
      entry["defect"] = i.defect;
      entry["position_error_mm"] = i.position_error_mm;
      entry["depth_mm"] = i.depth_mm ? json(*i.depth_mm) : json(nullptr);
    }
    if (!i.problem.empty()) entry["problem"] = i.problem;
    inserts.push_back(std::move(entry));
  }
  return {{"verdict", v.pass ? "pass" : "fail"}, {"standard", v.standard},       {"date", v.date},
          {"inserts", std::move(inserts)},       {"false_calls", v.false_calls}, {"problems", v.problems}};
}

}  // namespace thermocell::controller
