#include <catch2/catch.hpp>

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include <opencv2/imgcodecs.hpp>

#include "config/load.hpp"
#include "reconstruction/geometry/frames.hpp"
#include "tests/support/dot_grid.hpp"
#include "tests/support/field_render.hpp"
#include "reconstruction/pipeline/field_io.hpp"
#include "reconstruction/mesh/mesh_io.hpp"
#include "reconstruction/lockin/record.hpp"
#include "tests/support/hand_eye_stations.hpp"
#include "tests/support/lockin_record.hpp"
#include "tests/support/spot_render.hpp"
#include "tests/support/synthetic.hpp"
#include "tests/support/run_command.hpp"
#include "tests/support/temp_dir.hpp"

using nlohmann::json;
using namespace thermocell;

namespace {

using Run = test::CommandRun;

Run run(const std::string& command) { return test::run_command(command); }

std::string recon() { return THERMOCELL_RECON_BINARY; }
std::string camera_file() { return (test::source_dir() / "config/calibration/thesis-camera.yaml").string(); }

json field_json(const Rigid3d& cam_from_part, double noise_px, std::mt19937_64& rng) {
  const CameraIntrinsics camera = test::thesis_camera();
  std::normal_distribution<double> noise(0, noise_px);
  json doc;
  doc["points"] = json::array();
  int id = 1;
  for (const auto& p : test::field_points(120, 30)) {
    const Eigen::Vector2d uv = project(camera, cam_from_part * p);
    doc["points"].push_back({{"id", id++}, {"part_mm", {p.x(), p.y(), p.z()}}, {"pixel", {uv.x() + noise(rng), uv.y() + noise(rng)}}});
  }
  return doc;
}

}  // namespace

TEST_CASE("thermocell-recon pose prints the pose of a field as JSON", "[cli]") {
  std::mt19937_64 rng(12);
  const Rigid3d truth = test::field_camera(120, 30, 2.0, rng);
  test::TempDir dir;
  const auto file = dir.write("points.json", field_json(truth, 0.1, rng).dump());
  const Run r = run(recon() + " pose --intrinsics " + camera_file() + " --correspondences " + file.string());
  REQUIRE(r.exit_code == 0);
  const json out = json::parse(r.out);
  const auto xyzabc = out["cam_from_part"]["kuka_xyzabc"].get<std::vector<double>>();
  const Rigid3d estimate = from_kuka({xyzabc[0], xyzabc[1], xyzabc[2], xyzabc[3], xyzabc[4], xyzabc[5]});
  CHECK((estimate.inverse().translation() - truth.inverse().translation()).norm() < 2.0);
  CHECK(rotation_angle_between(estimate, truth) * 180 / M_PI < 0.1);
  CHECK(out["rms_px"].get<double>() < 0.3);
  CHECK(out["est_error_mm"].get<double>() > 0);
  CHECK(out["outliers"].empty());
  CHECK(out["residuals_px"].size() == 9);
  CHECK(out["cam_from_part"]["matrix"].size() == 4);
  CHECK(out["coplanarity"]["singular_value_ratio"].get<double>() < 0.05);
}

TEST_CASE("thermocell-recon pose rejects bad input with exit code 2 and says what", "[cli]") {
  std::mt19937_64 rng(13);
  const Rigid3d truth = test::field_camera(0, 0, 1.0, rng);
  test::TempDir dir;
  json doc = field_json(truth, 0, rng);

  json few = doc;
  few["points"].erase(few["points"].begin() + 3, few["points"].end());
  Run r = run(recon() + " pose --intrinsics " + camera_file() + " --correspondences " + dir.write("few.json", few.dump()).string());
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.out, Catch::Contains("points: PnP needs at least 4 points, got 3"));

  json twice = doc;
  twice["points"][4]["id"] = 2;
  r = run(recon() + " pose --intrinsics " + camera_file() + " --correspondences " + dir.write("twice.json", twice.dump()).string());
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.out, Catch::Contains("points[4].id: id 2 appears twice"));

  json nan = doc;
  nan["points"][2]["pixel"][1] = nullptr;  // what a NaN becomes in JSON
  r = run(recon() + " pose --intrinsics " + camera_file() + " --correspondences " + dir.write("nan.json", nan.dump()).string());
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.out, Catch::Contains("points[2].pixel[1]: expected a number, got null"));

  r = run(recon() + " pose --intrinsics " + camera_file() + " --correspondences " + (dir.path() / "missing.json").string());
  CHECK(r.exit_code == 2);

  r = run(recon() + " pose --intrinsics " + camera_file() + " --correspondences " + dir.write("text.json", "{points: [").string());
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.out, Catch::Contains("not valid JSON"));

  // Valid input that gives no pose: DLT on a nearly planar field.
  r = run(recon() + " pose --method dlt --intrinsics " + camera_file() + " --correspondences " + dir.write("ok.json", doc.dump()).string());
  CHECK(r.exit_code == 3);
  CHECK_THAT(r.out, Catch::Contains("nearly coplanar"));
}

TEST_CASE("thermocell-calib intrinsics writes a camera file from circle-grid images", "[cli][calibration]") {
  std::mt19937_64 rng(21);
  const CameraIntrinsics truth = test::thesis_camera();
  const CircleGrid grid{7, 6, 20, false};
  test::TempDir dir;
  std::string images;
  const auto views = test::calibration_views(6, rng);
  for (std::size_t i = 0; i < views.size(); ++i) {
    const auto file = dir.path() / ("view" + std::to_string(i) + ".tiff");
    REQUIRE(cv::imwrite(file.string(), test::render_dot_grid(truth, grid, 4.5, views[i], true, rng)));
    images += " " + file.string();
  }
  const auto camera_out = dir.path() / "camera.yaml";
  const Run r = run(std::string(THERMOCELL_CALIB_BINARY) + " intrinsics --grid 7x6 --spacing-mm 20 --out " +
                    camera_out.string() + " --images" + images);
  REQUIRE(r.exit_code == 0);
  const json summary = json::parse(r.out);
  CHECK(summary["images"].size() == 6);
  for (const auto& image : summary["images"]) CHECK(image["inverted"].get<bool>());
  const CameraIntrinsics written = config::load_intrinsics(camera_out);
  CHECK(written.fx == Approx(truth.fx).epsilon(0.02));
  CHECK(written.width_px == 640);

  const Run bad = run(std::string(THERMOCELL_CALIB_BINARY) + " intrinsics --grid 7by6 --out x.yaml --images" + images);
  CHECK(bad.exit_code == 2);
  CHECK_THAT(bad.out, Catch::Contains("--grid: expected COLUMNSxROWS"));
}

TEST_CASE("thermocell-calib hand-eye writes the flange_from_cam that the cell loads", "[cli][handeye]") {
  std::mt19937_64 rng(22);
  const Rigid3d truth = from_kuka({17.711, 38.240, 705.076, 150.584, -0.236, -35.485});
  const auto stations = test::hand_eye_stations(truth, from_kuka({1500, 0, 100, 0, 0, 0}), 10, 0.05, 0.005, rng);
  json doc;
  doc["stations"] = json::array();
  for (const auto& s : stations) {
    const KukaPose f = to_kuka(s.base_from_flange);
    const KukaPose c = to_kuka(s.cam_from_target);
    doc["stations"].push_back({{"base_from_flange", {f.x_mm, f.y_mm, f.z_mm, f.a_deg, f.b_deg, f.c_deg}},
                               {"cam_from_target", {c.x_mm, c.y_mm, c.z_mm, c.a_deg, c.b_deg, c.c_deg}}});
  }
  test::TempDir dir;
  const auto out = dir.path() / "hand-eye.yaml";
  const Run r = run(std::string(THERMOCELL_CALIB_BINARY) + " hand-eye --standoff-mm 550 --stations " +
                    dir.write("stations.json", doc.dump()).string() + " --out " + out.string());
  REQUIRE(r.exit_code == 0);
  CHECK(json::parse(r.out)["methods"].size() == 6);
  const Rigid3d written = config::load_hand_eye(out);
  CHECK((written.translation() - truth.translation()).norm() < 1.0);
  CHECK(rotation_angle_between(written, truth) * 180 / M_PI < 0.05);
}

TEST_CASE("thermocell-recon lockin demodulates a recorded sequence into float TIFFs", "[cli][lockin]") {
  test::RecordSpec spec;
  spec.width = 40;
  spec.height = 30;
  spec.noise = 1.0;
  spec.quantize = true;
  test::TempDir dir;
  {
    std::mt19937_64 rng(5);
    RecordWriter writer(dir.path() / "field3_0.1hz", spec.width, spec.height);
    test::generate_record(spec, rng, [&](const test::RecordFrame& f) { writer.write(f.mono16.data(), spec.width, f.id, f.time_s); });
    writer.close();
  }
  const std::string csv = (dir.path() / "field3_0.1hz.csv").string();
  const auto out = dir.path() / "out";
  const Run r = run(recon() + " lockin --record " + csv + " --frequency-hz 0.1 --phase-ref-s 3 --transient-periods 1 " +
                    "--periods 5 --out " + out.string());
  REQUIRE(r.exit_code == 0);
  const json summary = json::parse(std::ifstream(out / "lockin.json"));
  CHECK(summary["valid"].get<bool>());
  CHECK(summary["stats"]["frames_used"].get<int>() == 1250);
  const cv::Mat amplitude = cv::imread((out / "amplitude.tiff").string(), cv::IMREAD_UNCHANGED);
  const cv::Mat phase = cv::imread((out / "phase.tiff").string(), cv::IMREAD_UNCHANGED);
  REQUIRE(amplitude.type() == CV_32FC1);
  REQUIRE(amplitude.cols == 40);
  CHECK(cv::mean(amplitude)[0] == Approx(spec.amplitude).epsilon(0.01));
  CHECK(cv::mean(phase)[0] == Approx(spec.phase_rad).margin(0.01));
  for (const char* name : {"offset", "drift", "noise", "snr"}) CHECK(std::filesystem::exists(out / (std::string(name) + ".tiff")));

  // A record whose CSV lists more frames than the data holds is bad input.
  {
    std::ofstream csv_append(csv, std::ios::app);
    csv_append << "99999,1000.0\n";
  }
  const Run bad = run(recon() + " lockin --record " + csv + " --frequency-hz 0.1 --phase-ref-s 3 --periods 5 --out " + out.string());
  CHECK(bad.exit_code == 2);
  CHECK_THAT(bad.out, Catch::Contains("the CSV lists 1576 frames"));
}

TEST_CASE("thermocell-recon spot prints the spot as JSON, or why there is none", "[cli][spots]") {
  std::mt19937_64 rng(31);
  test::TempDir dir;
  const cv::Mat background = test::noisy_background(640, 512, 1000, 2.0, rng);
  cv::Mat frame = background.clone();
  test::add_spot(frame, {250.3, 180.7, 2.5, 1.5, 0.3, 400});
  cv::Mat frame16, background16;
  frame.convertTo(frame16, CV_16U);
  background.convertTo(background16, CV_16U);
  const auto frame_file = (dir.path() / "spot.tiff").string();
  const auto background_file = (dir.path() / "off.tiff").string();
  REQUIRE(cv::imwrite(frame_file, frame16));
  REQUIRE(cv::imwrite(background_file, background16));

  const Run r = run(recon() + " spot --frame " + frame_file + " --background " + background_file + " --predict 255 178 --radius 30");
  REQUIRE(r.exit_code == 0);
  const json spot = json::parse(r.out);
  CHECK(spot["found"].get<bool>());
  CHECK(std::abs(spot["pixel"][0].get<double>() - 250.3) < 0.1);
  CHECK(std::abs(spot["pixel"][1].get<double>() - 180.7) < 0.1);
  CHECK(spot["ellipse"]["sigma_major_px"].get<double>() == Approx(2.5).epsilon(0.1));
  CHECK(spot["method"] == "gaussian_fit");

  const Run none = run(recon() + " spot --frame " + background_file + " --background " + background_file);
  CHECK(none.exit_code == 3);
  CHECK_THAT(none.out, Catch::Contains("no spot accepted: no spot"));

  const Run missing = run(recon() + " spot --frame " + (dir.path() / "nothing.tiff").string());
  CHECK(missing.exit_code == 2);
}

TEST_CASE("thermocell-recon texture rebuilds the model from saved fields", "[cli][texture]") {
  test::TempDir dir;
  const Mesh plate = make_flat_plate(290, 130, 2);  // inside the two 178 x 143 mm footprints
  write_ply(dir.path() / "part.ply", plate, plate.vertices, {}, {}, {});
  // Two fields of a phase ramp with a dark disc at (30, 10).
  const auto phase = [](const Eigen::Vector3d& p) {
    return static_cast<float>(-0.5 + 0.0004 * p.x() - ((p - Eigen::Vector3d(30, 10, 0)).norm() < 8 ? 0.1 : 0.0));
  };
  const auto amplitude = [](const Eigen::Vector3d&) { return 12.0f; };
  for (const auto& [id, x] : {std::pair{1, -60.0}, std::pair{2, 60.0}}) {
    FieldData field;
    field.field_id = id;
    field.camera = {test::thesis_camera(), test::camera_above({x, 0, 0}, 550)};
    field.layers.push_back({0.1, test::render_field(field.camera.intrinsics, field.camera.cam_from_part, test::hit_plate, amplitude),
                            test::render_field(field.camera.intrinsics, field.camera.cam_from_part, test::hit_plate, phase)});
    write_field(dir.path() / "fields" / std::to_string(id), field);
  }
  const auto out = dir.path() / "model";
  const Run r = run(recon() + " texture --mesh " + (dir.path() / "part.ply").string() + " --fields " +
                    (dir.path() / "fields").string() + " --out " + out.string());
  REQUIRE(r.exit_code == 0);
  const json summary = json::parse(std::ifstream(out / "model.json"));
  CHECK(summary["fields"].size() == 2);
  CHECK(summary["coverage"]["seen_fraction"].get<double>() > 0.97);
  REQUIRE(summary["defects"].size() == 1);
  CHECK(std::abs(summary["defects"][0]["centroid_mm"][0].get<double>() - 30) < 1);
  CHECK(std::abs(summary["defects"][0]["centroid_mm"][1].get<double>() - 10) < 1);
  CHECK(std::filesystem::exists(out / "model.glb"));
  CHECK(std::filesystem::exists(out / "layers_1.13mm.ply"));

  const Run bad = run(recon() + " texture --mesh " + (dir.path() / "nothing.stl").string() + " --fields " +
                      (dir.path() / "fields").string() + " --out " + out.string());
  CHECK(bad.exit_code == 2);
  CHECK_THAT(bad.out, Catch::Contains("no such mesh file"));
}

TEST_CASE("thermocell-recon job names a folder that is no job, and a job with no field measured", "[cli][job]") {
  test::TempDir dir;
  const Run none = run(recon() + " job " + dir.path().string() + " --out " + (dir.path() / "out").string());
  CHECK(none.exit_code == 2);
  CHECK_THAT(none.out, Catch::Contains(dir.path().string() + ": not a job folder (no journal.jsonl)"));

  std::ofstream(dir.path() / "journal.jsonl") << R"({"event":"created","t":0,"plan":"demo","fields":[1,2]})" << "\n";
  const Run empty = run(recon() + " job " + dir.path().string() + " --out " + (dir.path() / "out").string());
  CHECK(empty.exit_code == 3);
  CHECK_THAT(empty.out, Catch::Contains("no field is journaled complete"));
  CHECK_FALSE(std::filesystem::exists(dir.path() / "out" / "report.json"));
}
