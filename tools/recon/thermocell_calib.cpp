// thermocell-calib: camera intrinsics from circle-grid images, and hand-eye from
// robot stations. Writes the calibration files the cell configuration names and
// prints a JSON summary. Exit codes: 0 done, 2 bad input, 3 no calibration (why on stderr).
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <fstream>
#include <iostream>
#include <tuple>

#include "config/load.hpp"
#include "reconstruction/geometry/frames.hpp"
#include "reconstruction/camera/handeye.hpp"
#include "reconstruction/camera/intrinsic_calibration.hpp"
#include "tools/grid_option.hpp"

namespace {

using nlohmann::json;
constexpr int kBadInput = 2;
constexpr int kNoResult = 3;

int intrinsics_command(const std::vector<std::string>& files, const std::string& grid_text, double spacing_mm,
                       bool asymmetric, bool estimate_k3, const std::string& out_file) {
  thermocell::CircleGrid grid;
  grid.spacing_mm = spacing_mm;
  grid.asymmetric = asymmetric;
  const auto size = thermocell::tools::parse_grid(grid_text);
  if (size) std::tie(grid.columns, grid.rows) = *size;
  if (!size || grid.columns < 2 || grid.rows < 2) {
    std::cerr << "thermocell-calib intrinsics: --grid: expected COLUMNSxROWS such as 7x6, got '" << grid_text << "'\n";
    return kBadInput;
  }
  std::vector<cv::Mat> images;
  for (const auto& file : files) {
    cv::Mat image = cv::imread(file, cv::IMREAD_UNCHANGED);
    if (image.empty()) {
      std::cerr << "thermocell-calib intrinsics: " << file << ": cannot read the image\n";
      return kBadInput;
    }
    if (image.channels() != 1) {
      std::cerr << "thermocell-calib intrinsics: " << file << ": expected a one-channel image, got "
                << image.channels() << " channels\n";
      return kBadInput;
    }
    if (!images.empty() && image.size() != images.front().size()) {
      std::cerr << "thermocell-calib intrinsics: " << file << ": size differs from the first image\n";
      return kBadInput;
    }
    images.push_back(image);
  }
  const thermocell::IntrinsicCalibration result = thermocell::calibrate_intrinsics(images, files, grid, estimate_k3);
  if (!result.ok) {
    std::cerr << "thermocell-calib intrinsics: no calibration: " << result.failure << "\n";
    return kNoResult;
  }
  thermocell::config::save_intrinsics(out_file, result.camera, result.rms_px,
                                      "circle grid " + grid_text + " at " + std::to_string(spacing_mm) + " mm, " +
                                          std::to_string(files.size()) + " images");
  json summary;
  const auto& c = result.camera;
  summary["camera_file"] = out_file;
  summary["rms_px"] = result.rms_px;
  summary["intrinsics"] = {{"fx", c.fx}, {"fy", c.fy}, {"cx", c.cx}, {"cy", c.cy}, {"skew", c.skew},
                           {"distortion", {c.k1, c.k2, c.p1, c.p2, c.k3}}};
  summary["images"] = json::array();
  for (const auto& image : result.images) {
    summary["images"].push_back(
        {{"name", image.name}, {"found", image.found}, {"inverted", image.inverted}, {"rms_px", image.rms_px}});
  }
  std::cout << summary.dump(2) << "\n";
  return 0;
}

thermocell::Rigid3d kuka_from_json(const json& v, const std::string& where) {
  if (!v.is_array() || v.size() != 6) throw std::runtime_error(where + ": expected [X, Y, Z, A, B, C] (mm, deg)");
  std::array<double, 6> a{};
  for (std::size_t i = 0; i < 6; ++i) {
    if (!v[i].is_number()) throw std::runtime_error(where + "[" + std::to_string(i) + "]: expected a number");
    a[i] = v[i].get<double>();
  }
  return thermocell::from_kuka({a[0], a[1], a[2], a[3], a[4], a[5]});
}

int hand_eye_command(const std::string& stations_file, const std::string& method_name, double standoff_mm,
                     const std::string& out_file) {
  std::vector<thermocell::HandEyeStation> stations;
  try {
    std::ifstream in(stations_file);
    if (!in) throw std::runtime_error("cannot open the file");
    const json doc = json::parse(in);
    if (!doc.contains("stations") || !doc["stations"].is_array()) {
      throw std::runtime_error("expected an object with a list 'stations'");
    }
    for (std::size_t i = 0; i < doc["stations"].size(); ++i) {
      const json& s = doc["stations"][i];
      const std::string where = "stations[" + std::to_string(i) + "]";
      if (!s.is_object() || !s.contains("base_from_flange") || !s.contains("cam_from_target")) {
        throw std::runtime_error(where + ": expected base_from_flange and cam_from_target");
      }
      stations.push_back({kuka_from_json(s["base_from_flange"], where + ".base_from_flange"),
                          kuka_from_json(s["cam_from_target"], where + ".cam_from_target")});
    }
  } catch (const std::exception& e) {
    std::cerr << "thermocell-calib hand-eye: " << stations_file << ": " << e.what() << "\n";
    return kBadInput;
  }
  using thermocell::HandEyeMethod;
  const std::vector<HandEyeMethod> all = {HandEyeMethod::TsaiLenz,     HandEyeMethod::OpenCvTsai,
                                          HandEyeMethod::OpenCvPark,   HandEyeMethod::OpenCvHoraud,
                                          HandEyeMethod::OpenCvAndreff, HandEyeMethod::OpenCvDaniilidis};
  json summary;
  summary["methods"] = json::array();
  std::optional<thermocell::HandEyeResult> chosen;
  for (HandEyeMethod m : all) {
    const thermocell::HandEyeResult r = thermocell::calibrate_hand_eye(stations, m);
    json entry = {{"method", std::string(thermocell::to_string(m))}, {"ok", r.ok}};
    if (r.ok) {
      const auto k = thermocell::to_kuka(r.flange_from_cam);
      entry["flange_from_cam"] = {k.x_mm, k.y_mm, k.z_mm, k.a_deg, k.b_deg, k.c_deg};
      entry["rms_translation_mm"] = r.rms_translation_mm;
      entry["rms_rotation_deg"] = r.rms_rotation_deg;
    } else {
      entry["failure"] = r.failure;
    }
    summary["methods"].push_back(entry);
    if (thermocell::to_string(m) == method_name) chosen = r;
  }
  if (!chosen || !chosen->ok) {
    std::cerr << "thermocell-calib hand-eye: no calibration with " << method_name << ": "
              << (chosen ? chosen->failure : "unknown method") << "\n";
    std::cout << summary.dump(2) << "\n";
    return kNoResult;
  }
  thermocell::config::save_hand_eye(out_file, chosen->flange_from_cam, standoff_mm,
                                    method_name + " from " + std::to_string(stations.size()) + " stations");
  summary["hand_eye_file"] = out_file;
  summary["method"] = method_name;
  std::cout << summary.dump(2) << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"thermocell-calib: camera and hand-eye calibration"};
  app.require_subcommand(1);

  CLI::App* intrinsics = app.add_subcommand("intrinsics", "camera intrinsics from circle-grid images");
  std::vector<std::string> images;
  std::string grid = "7x6", out;
  double spacing_mm = 20;
  bool asymmetric = false, estimate_k3 = false;
  intrinsics->add_option("--images", images, "8- or 16-bit one-channel images (TIFF, PNG)")->required();
  intrinsics->add_option("--grid", grid, "dots per row x rows, e.g. 7x6");
  intrinsics->add_option("--spacing-mm", spacing_mm, "dot spacing")->check(CLI::PositiveNumber);
  intrinsics->add_flag("--asymmetric", asymmetric, "asymmetric circle grid");
  intrinsics->add_flag("--estimate-k3", estimate_k3, "also fit k3 (held at 0 by default)");
  intrinsics->add_option("--out", out, "camera file to write")->required();

  CLI::App* hand_eye = app.add_subcommand("hand-eye", "flange_from_cam from robot stations");
  std::string stations, method = "tsai_lenz", he_out;
  double standoff_mm = 0;
  hand_eye->add_option("--stations", stations,
                       "JSON: {\"stations\": [{\"base_from_flange\": [X,Y,Z,A,B,C], \"cam_from_target\": [...]}]}")
      ->required();
  hand_eye->add_option("--method", method, "tsai_lenz (ours) or opencv_tsai, opencv_park, opencv_horaud, "
                                           "opencv_andreff, opencv_daniilidis");
  hand_eye->add_option("--standoff-mm", standoff_mm, "working distance of the calibration, recorded in the file");
  hand_eye->add_option("--out", he_out, "hand-eye file to write")->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kBadInput;
  }
  if (intrinsics->parsed()) return intrinsics_command(images, grid, spacing_mm, asymmetric, estimate_k3, out);
  return hand_eye_command(stations, method, standoff_mm, he_out);
}
