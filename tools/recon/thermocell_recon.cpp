// thermocell-recon: the reconstruction core from the command line, for offline
// work on saved field data. Exit codes: 0 done, 2 bad input (the message says
// what and where), 3 the input is valid but gives no result (the message says why).
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <fstream>
#include <iostream>
#include <set>

#include "config/error.hpp"
#include "config/load.hpp"
#include "reconstruction/frames.hpp"
#include "reconstruction/pnp.hpp"

namespace {

using nlohmann::json;
using thermocell::PnpCorrespondence;

constexpr int kBadInput = 2;
constexpr int kNoResult = 3;

struct InputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

json vector_json(const Eigen::VectorXd& v) {
  json out = json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) out.push_back(v(i));
  return out;
}

// Reads {"points": [{"id": 1, "part_mm": [x, y, z], "pixel": [u, v]}, ...]}.
std::vector<PnpCorrespondence> read_correspondences(const std::string& file) {
  std::ifstream in(file);
  if (!in) throw InputError(file + ": cannot open the file");
  json doc;
  try {
    doc = json::parse(in);
  } catch (const json::parse_error& e) {
    throw InputError(file + ": not valid JSON: " + e.what());
  }
  if (!doc.is_object() || !doc.contains("points") || !doc["points"].is_array()) {
    throw InputError(file + ": expected an object with a list 'points'");
  }
  std::vector<PnpCorrespondence> out;
  std::set<int> ids;
  const auto number = [&](const json& v, const std::string& where) {
    if (!v.is_number()) throw InputError(file + ": " + where + ": expected a number, got " + v.dump());
    const double d = v.get<double>();
    if (!std::isfinite(d)) throw InputError(file + ": " + where + ": not a finite number");
    return d;
  };
  for (std::size_t i = 0; i < doc["points"].size(); ++i) {
    const json& p = doc["points"][i];
    const std::string where = "points[" + std::to_string(i) + "]";
    if (!p.is_object()) throw InputError(file + ": " + where + ": expected an object");
    for (const auto& [key, value] : p.items()) {
      if (key != "id" && key != "part_mm" && key != "pixel") {
        throw InputError(file + ": " + where + ": unknown key '" + key + "' (expected id, part_mm, pixel)");
      }
    }
    if (!p.contains("id") || !p["id"].is_number_integer()) throw InputError(file + ": " + where + ".id: expected an integer");
    if (!p.contains("part_mm") || !p["part_mm"].is_array() || p["part_mm"].size() != 3) {
      throw InputError(file + ": " + where + ".part_mm: expected [x, y, z] in mm");
    }
    if (!p.contains("pixel") || !p["pixel"].is_array() || p["pixel"].size() != 2) {
      throw InputError(file + ": " + where + ".pixel: expected [u, v] in pixels");
    }
    PnpCorrespondence c;
    c.id = p["id"].get<int>();
    if (!ids.insert(c.id).second) throw InputError(file + ": " + where + ".id: id " + std::to_string(c.id) + " appears twice");
    for (int k = 0; k < 3; ++k) c.point_in_part(k) = number(p["part_mm"][k], where + ".part_mm[" + std::to_string(k) + "]");
    for (int k = 0; k < 2; ++k) c.pixel(k) = number(p["pixel"][k], where + ".pixel[" + std::to_string(k) + "]");
    out.push_back(c);
  }
  if (out.size() < 4) {
    throw InputError(file + ": points: PnP needs at least 4 points, got " + std::to_string(out.size()));
  }
  return out;
}

int pose_command(const std::string& intrinsics_file, const std::string& correspondences_file,
                 const std::string& method_name, bool refine, bool keep_outliers, double sigma_px) {
  thermocell::CameraIntrinsics camera;
  std::vector<PnpCorrespondence> correspondences;
  try {
    camera = thermocell::config::load_intrinsics(intrinsics_file);
    correspondences = read_correspondences(correspondences_file);
  } catch (const std::exception& e) {
    std::cerr << "thermocell-recon pose: " << e.what() << "\n";
    return kBadInput;
  }
  thermocell::PnpOptions options;
  options.method = *thermocell::pnp_method_from_string(method_name);
  options.refine = refine;
  options.reject_outlier = !keep_outliers;
  options.pixel_sigma_px = sigma_px;
  const thermocell::PnpResult r = thermocell::solve_pnp(camera, correspondences, options);
  if (!r.ok) {
    std::cerr << "thermocell-recon pose: no pose: " << r.failure << "\n";
    return kNoResult;
  }
  const thermocell::KukaPose k = thermocell::to_kuka(r.cam_from_part);
  json out;
  out["cam_from_part"] = {{"kuka_xyzabc", {k.x_mm, k.y_mm, k.z_mm, k.a_deg, k.b_deg, k.c_deg}}, {"matrix", json::array()}};
  const Eigen::Matrix4d m = r.cam_from_part.matrix();
  for (int row = 0; row < 4; ++row) out["cam_from_part"]["matrix"].push_back(vector_json(m.row(row).transpose()));
  const thermocell::KukaPose camera_in_part = thermocell::to_kuka(r.cam_from_part.inverse());
  out["part_from_cam_kuka_xyzabc"] = {camera_in_part.x_mm, camera_in_part.y_mm, camera_in_part.z_mm,
                                      camera_in_part.a_deg, camera_in_part.b_deg, camera_in_part.c_deg};
  out["method"] = std::string(thermocell::to_string(r.method));
  out["refined"] = r.refined;
  out["rms_px"] = r.rms_px;
  out["est_error_mm"] = r.est_error_mm;
  out["coplanarity"] = {{"rms_distance_mm", r.coplanarity.rms_distance_mm},
                        {"singular_value_ratio", r.coplanarity.singular_value_ratio},
                        {"normal", vector_json(r.coplanarity.normal)}};
  out["outliers"] = json::array();
  for (const auto& o : r.outliers) out["outliers"].push_back({{"id", o.id}, {"residual_px", o.residual_px}});
  out["residuals_px"] = json::array();
  for (std::size_t i = 0; i < correspondences.size(); ++i) {
    out["residuals_px"].push_back({{"id", correspondences[i].id}, {"residual_px", r.residuals_px[i]}});
  }
  std::cout << out.dump(2) << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"thermocell-recon: camera pose, lock-in and texturing from saved field data"};
  app.require_subcommand(1);

  CLI::App* pose = app.add_subcommand("pose", "camera pose from 2D-3D correspondences (PnP)");
  std::string intrinsics, correspondences, method = "auto";
  bool refine = false, keep_outliers = false;
  double sigma_px = 0.3;
  pose->add_option("--intrinsics", intrinsics, "camera file (thermocell or OpenCV FileStorage)")->required();
  pose->add_option("--correspondences", correspondences,
                   "JSON: {\"points\": [{\"id\": 1, \"part_mm\": [x, y, z], \"pixel\": [u, v]}, ...]}")
      ->required();
  pose->add_option("--method", method, "auto, dlt, epnp, lhm or ppnp")
      ->check(CLI::IsMember({"auto", "dlt", "epnp", "lhm", "ppnp"}));
  pose->add_flag("--refine", refine, "Levenberg-Marquardt refinement of the reprojection error (always on with auto)");
  pose->add_flag("--keep-outliers", keep_outliers, "do not drop a gross outlier");
  pose->add_option("--pixel-sigma", sigma_px, "expected spot noise in px (outlier threshold, error estimate)")
      ->check(CLI::PositiveNumber);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kBadInput;
  }
  if (pose->parsed()) return pose_command(intrinsics, correspondences, method, refine || method == "auto", keep_outliers, sigma_px);
  return kBadInput;
}
