// thermocell-recon: the reconstruction core from the command line, for offline
// work on saved field data. Exit codes: 0 done, 2 bad input (the message says
// what and where), 3 the input is valid but gives no result (the message says why).
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <chrono>
#include <fstream>
#include <iostream>
#include <set>

#include "core/durable_file.hpp"
#include "core/error.hpp"
#include "config/load.hpp"
#include "config/part_mesh.hpp"
#include "config/reach_check.hpp"
#include "config/web.hpp"
#include "controller/job_store.hpp"
#include "controller/report.hpp"
#include "controller/report_html.hpp"
#include "reconstruction/geometry/frames.hpp"
#include "reconstruction/pipeline/field_io.hpp"
#include "reconstruction/lockin/lockin.hpp"
#include "reconstruction/mesh/mesh_io.hpp"
#include "reconstruction/model/model_export.hpp"
#include "reconstruction/pipeline/pipeline.hpp"
#include "reconstruction/camera/pnp.hpp"
#include "reconstruction/lockin/record.hpp"
#include "reconstruction/spots/spots.hpp"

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

void write_float_tiff(const std::filesystem::path& file, const std::vector<float>& values, int width, int height) {
  thermocell::write_float_tiff(file, cv::Mat(height, width, CV_32FC1, const_cast<float*>(values.data())));
}

int lockin_command(const std::string& record_file, double frequency_hz, double phase_ref_s, int transient_periods,
                   double periods, const std::string& out_dir) {
  std::optional<thermocell::RecordReader> reader;
  try {
    reader.emplace(record_file);
    std::filesystem::create_directories(out_dir);
  } catch (const std::exception& e) {
    std::cerr << "thermocell-recon lockin: " << e.what() << "\n";
    return kBadInput;
  }
  thermocell::LockInSettings settings;
  settings.width = reader->width();
  settings.height = reader->height();
  settings.frequency_hz = frequency_hz;
  settings.phase_reference_s = phase_ref_s;
  settings.transient_periods = transient_periods;
  settings.measurement_periods = periods;
  thermocell::LockInDemodulator demodulator(settings);
  thermocell::RecordedFrame frame;
  try {
    while (reader->next(frame)) demodulator.add_frame(frame.pixels.data(), settings.width, frame.id, frame.time_s);
  } catch (const std::exception& e) {
    std::cerr << "thermocell-recon lockin: " << e.what() << "\n";
    return kBadInput;
  }
  const thermocell::LockInResult r = demodulator.finish();
  const std::filesystem::path dir(out_dir);
  json summary;
  summary["valid"] = r.valid;
  if (!r.valid) summary["invalid_reason"] = r.invalid_reason;
  summary["frequency_hz"] = frequency_hz;
  summary["phase_reference_s"] = phase_ref_s;
  summary["window_s"] = {demodulator.window_start_s(), demodulator.window_end_s()};
  summary["stats"] = {{"frames_used", r.stats.frames_used},
                      {"frames_discarded", r.stats.frames_discarded},
                      {"frames_per_period", r.stats.frames_per_period},
                      {"mean_interval_s", r.stats.mean_interval_s},
                      {"interval_jitter_rms_s", r.stats.interval_jitter_rms_s},
                      {"max_interval_s", r.stats.max_interval_s},
                      {"covered_periods", r.stats.covered_periods},
                      {"gaps", r.stats.gaps}};
  if (!r.amplitude.empty()) {
    try {
      for (const auto& [name, image] : {std::pair{"amplitude", &r.amplitude}, std::pair{"phase", &r.phase},
                                        std::pair{"offset", &r.offset}, std::pair{"drift", &r.drift},
                                        std::pair{"noise", &r.noise}, std::pair{"snr", &r.snr}}) {
        const auto file = dir / (std::string(name) + ".tiff");
        write_float_tiff(file, *image, r.width, r.height);
        summary["images"][name] = file.string();
      }
    } catch (const std::exception& e) {
      std::cerr << "thermocell-recon lockin: " << e.what() << "\n";
      return kBadInput;
    }
  }
  std::ofstream(dir / "lockin.json") << summary.dump(2) << "\n";
  std::cout << summary.dump(2) << "\n";
  if (!r.valid) {
    std::cerr << "thermocell-recon lockin: the record is not valid: " << r.invalid_reason << "\n";
    return kNoResult;
  }
  return 0;
}

json spot_json(int id, const thermocell::SpotDetection& d) {
  json out;
  if (id != 0) out["id"] = id;
  out["found"] = d.found;
  if (!d.found) {
    out["rejection"] = std::string(thermocell::to_string(d.rejection));
    out["reason"] = d.reason;
    return out;
  }
  const auto& s = d.spot;
  out["pixel"] = {s.pixel.x(), s.pixel.y()};
  out["covariance_px2"] = {{s.covariance(0, 0), s.covariance(0, 1)}, {s.covariance(1, 0), s.covariance(1, 1)}};
  out["snr"] = s.peak_snr;
  out["ncc"] = s.ncc;
  out["amplitude"] = s.amplitude;
  out["ellipse"] = {{"sigma_major_px", s.sigma_major_px}, {"sigma_minor_px", s.sigma_minor_px}, {"angle_rad", s.angle_rad}};
  out["method"] = s.gaussian_fit ? "gaussian_fit" : "ncc_interpolation";
  return out;
}

int spot_command(const std::string& frame_file, const std::string& background_file, const std::vector<double>& predict,
                 double radius, const std::string& expected_file, thermocell::SpotOptions options) {
  const cv::Mat frame = cv::imread(frame_file, cv::IMREAD_UNCHANGED);
  if (frame.empty() || frame.channels() != 1) {
    std::cerr << "thermocell-recon spot: " << frame_file << ": cannot read a one-channel image\n";
    return kBadInput;
  }
  cv::Mat background;
  if (!background_file.empty()) {
    background = cv::imread(background_file, cv::IMREAD_UNCHANGED);
    if (background.empty() || background.size() != frame.size() || background.channels() != 1) {
      std::cerr << "thermocell-recon spot: " << background_file << ": cannot read a one-channel image of the frame's size\n";
      return kBadInput;
    }
  }
  if (!predict.empty()) {
    options.predicted_px = Eigen::Vector2d(predict[0], predict[1]);
    options.search_radius_px = radius;
  }
  if (expected_file.empty()) {
    const thermocell::SpotDetection d = thermocell::detect_spot(frame, background, options);
    if (!d.found) {
      std::cerr << "thermocell-recon spot: no spot accepted: " << thermocell::to_string(d.rejection) << ": " << d.reason << "\n";
      return kNoResult;
    }
    std::cout << spot_json(0, d).dump() << "\n";
    return 0;
  }
  std::vector<thermocell::ExpectedSpot> expected;
  try {
    std::ifstream in(expected_file);
    if (!in) throw std::runtime_error("cannot open the file");
    const json doc = json::parse(in);
    for (const auto& e : doc.at("spots")) {
      expected.push_back({e.at("id").get<int>(), {e.at("predict").at(0).get<double>(), e.at("predict").at(1).get<double>()}});
    }
  } catch (const std::exception& e) {
    std::cerr << "thermocell-recon spot: " << expected_file << ": expected {\"spots\": [{\"id\": 1, \"predict\": [u, v]}]}: "
              << e.what() << "\n";
    return kBadInput;
  }
  int found = 0;
  for (const auto& a : thermocell::detect_spots(frame, background, expected, options, radius > 0 ? radius : 40)) {
    std::cout << spot_json(a.id, a.detection).dump() << "\n";
    found += a.detection.found ? 1 : 0;
  }
  if (found == 0) {
    std::cerr << "thermocell-recon spot: none of the " << expected.size() << " expected spots was accepted\n";
    return kNoResult;
  }
  return 0;
}

json defect_json(const thermocell::Defect& d) {
  return {{"id", d.id},
          {"centroid_mm", {d.centroid_in_part.x(), d.centroid_in_part.y(), d.centroid_in_part.z()}},
          {"area_mm2", d.area_mm2},
          {"equivalent_diameter_mm", d.equivalent_diameter_mm},
          {"depth_mm", d.depth_mm},
          {"contrast_rad", d.contrast_rad},
          {"fields", d.fields}};
}

// Stored fields with their poses as pose.json holds them (no spots, no plan): the
// one pipeline with the robot method, which keeps each field's stored pose.
int texture_command(const std::string& mesh_file, const std::string& fields_dir, const std::string& out_dir,
                    double diffusivity, const std::string& policy_name) {
  thermocell::LoadedMesh loaded;
  std::vector<thermocell::FieldData> fields;
  try {
    loaded = thermocell::load_mesh(mesh_file);
    fields = thermocell::read_fields(fields_dir);
    if (fields.empty()) throw std::runtime_error(fields_dir + ": no field folders with a pose.json");
  } catch (const std::exception& e) {
    std::cerr << "thermocell-recon texture: " << e.what() << "\n";
    return kBadInput;
  }
  thermocell::PipelineSettings settings;
  settings.pose_method = thermocell::PoseMethod::Robot;
  settings.stitch = policy_name == "first_wins"  ? thermocell::StitchPolicy::FirstWins
                    : policy_name == "feathered" ? thermocell::StitchPolicy::Feathered
                                                 : thermocell::StitchPolicy::BestView;
  settings.laminate.diffusivity_mm2_s = diffusivity;
  for (const auto& field : fields) {
    for (const auto& layer : field.layers) {
      if (std::find(settings.frequencies_hz.begin(), settings.frequencies_hz.end(), layer.frequency_hz) == settings.frequencies_hz.end()) {
        settings.frequencies_hz.push_back(layer.frequency_hz);
      }
    }
  }
  thermocell::ReconstructionPipeline pipeline(std::move(loaded.mesh), fields.front().camera.intrinsics, settings);
  json summary;
  for (auto& field : fields) {
    thermocell::FieldInput input;
    input.robot.field_id = field.field_id;
    input.robot.cam_from_part = field.camera.cam_from_part;
    input.images = std::move(field);
    const thermocell::FieldReconstruction r = pipeline.add_field(std::move(input));
    summary["fields"].push_back({{"field_id", r.field_id}, {"visible_vertices", r.visible_vertices}});
  }
  thermocell::ReconstructionSummary result = pipeline.finish();
  try {
    pipeline.write_model(out_dir, result);
  } catch (const std::exception& e) {
    std::cerr << "thermocell-recon texture: " << e.what() << "\n";
    return kBadInput;
  }
  const thermocell::Coverage& coverage = result.coverage;
  summary["policy"] = std::string(thermocell::to_string(settings.stitch));
  summary["coverage"] = {{"vertices", coverage.vertices}, {"unseen_vertices", coverage.unseen_vertices},
                         {"area_mm2", coverage.area_mm2}, {"unseen_area_mm2", coverage.unseen_area_mm2},
                         {"seen_fraction", coverage.seen_fraction()}};
  for (const auto& layer : result.layers) summary["layers"].push_back({{"frequency_hz", layer.frequency_hz}, {"depth_mm", layer.depth_mm}});
  summary["defects"] = json::array();
  for (const auto& d : result.defects) summary["defects"].push_back(defect_json(d));
  for (const auto& f : result.files) summary["files"].push_back(f.string());
  std::ofstream(std::filesystem::path(out_dir) / "model.json") << summary.dump(2) << "\n";
  std::cout << summary.dump(2) << "\n";
  return 0;
}

// A stored job re-processed as the cell processed it: its plan as run (plan.yaml),
// its journaled fields, the cell's camera as each field's pose.json names it; the
// device statistics the daemon's report.json recorded are carried over, since they
// are the measurement's and not the reconstruction's.
int job_command(const std::filesystem::path& job_dir, const std::filesystem::path& out_dir, const std::string& cell_file,
                const std::string& scene_file) {
  namespace fs = std::filesystem;
  namespace controller = thermocell::controller;
  std::optional<thermocell::ReconstructionPipeline> pipeline;
  std::optional<controller::Job> job;
  thermocell::config::PlanConfig plan;
  std::optional<thermocell::config::SceneConfig> scene;
  controller::ReportInputs inputs;
  std::set<int> fields;
  try {
    if (!fs::exists(job_dir / "journal.jsonl")) throw InputError(job_dir.string() + ": not a job folder (no journal.jsonl)");
    job.emplace(job_dir, job_dir.filename().string(), true);
    fields = job->completed_fields();
    if (fields.empty()) {
      std::cerr << "thermocell-recon job: " << job_dir.string() << ": no field is journaled complete\n";
      return kNoResult;
    }
    plan = thermocell::config::load_plan(job_dir / "plan.yaml", job->plan_folder());
    std::vector<thermocell::ProjectorSite> projectors;
    if (!cell_file.empty()) projectors = thermocell::config::projector_sites(thermocell::config::load_cell_projectors(cell_file));
    if (!scene_file.empty()) scene = thermocell::config::load_scene(scene_file);
    const fs::path first = job_dir / "fields" / std::to_string(*fields.begin());
    pipeline.emplace(thermocell::config::build_part_mesh(plan.part), thermocell::read_field(first).camera.intrinsics,
                     thermocell::config::pipeline_settings(plan, std::move(projectors)));
    const fs::path daemon_report = job_dir / "report.json";
    if (fs::exists(daemon_report)) {
      std::ifstream in(daemon_report);
      const json recorded = json::parse(in, nullptr, false);
      if (recorded.is_object() && recorded.contains("devices")) inputs.devices = recorded["devices"];
      if (recorded.is_object() && recorded.contains("setup")) inputs.setup = recorded["setup"];
    }
    fs::create_directories(out_dir);
  } catch (const std::exception& e) {
    std::cerr << "thermocell-recon job: " << e.what() << "\n";
    return kBadInput;
  }
  const auto started = std::chrono::steady_clock::now();
  for (const int id : fields) pipeline->add_field(job_dir / "fields" / std::to_string(id));
  thermocell::ReconstructionSummary summary;
  json report;
  try {
    summary = pipeline->finish();
    pipeline->write_model(out_dir / "model", summary);
    inputs.plan = &plan;
    inputs.reconstruction = &summary;
    inputs.journal = job->records();
    inputs.truth = scene ? &*scene : nullptr;
    inputs.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    report = controller::build_report(inputs);
    thermocell::write_atomically(out_dir / "report.json", report.dump(2) + "\n");
    controller::write_report_html(report, out_dir, thermocell::config::WebConfig{}.three_js);
  } catch (const std::exception& e) {
    std::cerr << "thermocell-recon job: " << e.what() << "\n";
    return kNoResult;
  }
  std::cout << json{{"job", job->id()}, {"fields", summary.fields.size()}, {"defects", report["defects"].size()},
                    {"report", (out_dir / "report.json").string()}}
                   .dump()
            << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"thermocell-recon: camera pose, lock-in, texturing and whole jobs from saved field data"};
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

  CLI::App* lockin = app.add_subcommand("lockin", "demodulate a recorded frame sequence into amplitude and phase");
  std::string record, out_dir;
  double frequency_hz = 0, phase_ref_s = 0, periods = 0;
  int transient_periods = 0;
  lockin->add_option("--record", record, "the record's CSV (NAME.csv beside NAME.raw or NAME.tiff)")->required();
  lockin->add_option("--frequency-hz", frequency_hz, "excitation frequency")->required()->check(CLI::PositiveNumber);
  lockin->add_option("--phase-ref-s", phase_ref_s, "time of the excitation's zero phase, on the record's clock")->required();
  lockin->add_option("--transient-periods", transient_periods, "periods discarded after the phase reference")
      ->check(CLI::NonNegativeNumber);
  lockin->add_option("--periods", periods, "measurement periods demodulated")->required()->check(CLI::Range(1.0, 1e6));
  lockin->add_option("--out", out_dir, "folder for amplitude, phase, offset, drift, noise, snr (.tiff) and lockin.json")
      ->required();

  CLI::App* spot = app.add_subcommand("spot", "find a laser spot (or several) at sub-pixel precision");
  std::string frame_file, background_file, expected_file;
  std::vector<double> predict;
  double spot_radius = 0;
  thermocell::SpotOptions spot_options;
  spot->add_option("--frame", frame_file, "frame with the spot (16-bit or float TIFF)")->required();
  spot->add_option("--background", background_file, "the same view with the projector off");
  spot->add_option("--predict", predict, "predicted pixel U V")->expected(2);
  spot->add_option("--radius", spot_radius, "search radius around the prediction, px")->check(CLI::PositiveNumber);
  spot->add_option("--expected", expected_file, "several spots: {\"spots\": [{\"id\": 1, \"predict\": [u, v]}]}");
  spot->add_option("--template-sigma", spot_options.template_sigma_px, "Gaussian template sigma, px")->check(CLI::PositiveNumber);
  spot->add_option("--saturation", spot_options.saturation_level, "saturation level in the frame's counts");
  spot->add_option("--min-snr", spot_options.min_peak_snr, "weakest peak accepted");

  CLI::App* texture = app.add_subcommand("texture", "build the 3D model from saved field results");
  std::string mesh_file, fields_dir, model_dir, policy = "best_view";
  double diffusivity = 0.4;
  texture->add_option("--mesh", mesh_file, "the part mesh (.stl or .ply, part coordinates in mm)")->required();
  texture->add_option("--fields", fields_dir, "folder of field folders (pose.json, amplitude_<f>.tiff, phase_<f>.tiff)")->required();
  texture->add_option("--out", model_dir, "folder for layers_<depth>mm.ply, model.wrl, model.glb, coverage.ply, model.json")->required();
  texture->add_option("--diffusivity", diffusivity, "thermal diffusivity, mm^2/s (tomography depths)")->check(CLI::PositiveNumber);
  texture->add_option("--policy", policy, "stitching: best_view, first_wins, feathered")
      ->check(CLI::IsMember({"best_view", "first_wins", "feathered"}));

  CLI::App* job = app.add_subcommand("job", "re-process a stored job as the cell did: report.json, report.html and the model files");
  std::string job_dir, job_out, job_cell, job_scene;
  job->add_option("JOB_DIR", job_dir, "the job's folder (journal.jsonl, plan.yaml, fields/)")->required();
  job->add_option("--out", job_out, "folder for report.json, report.html and model/")->required();
  job->add_option("--cell", job_cell, "the cell file: its projectors say which draws each defect's outline");
  job->add_option("--scene", job_scene, "dry runs: the simulated scene, to grade the report against");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kBadInput;
  }
  if (pose->parsed()) return pose_command(intrinsics, correspondences, method, refine || method == "auto", keep_outliers, sigma_px);
  if (job->parsed()) return job_command(job_dir, job_out, job_cell, job_scene);
  if (texture->parsed()) return texture_command(mesh_file, fields_dir, model_dir, diffusivity, policy);
  if (spot->parsed()) return spot_command(frame_file, background_file, predict, spot_radius, expected_file, spot_options);
  if (lockin->parsed()) return lockin_command(record, frequency_hz, phase_ref_s, transient_periods, periods, out_dir);
  return kBadInput;
}
