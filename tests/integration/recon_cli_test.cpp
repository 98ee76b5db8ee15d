#include <catch2/catch.hpp>

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <random>

#include "reconstruction/frames.hpp"
#include "tests/support/synthetic.hpp"
#include "tests/support/temp_dir.hpp"

using nlohmann::json;
using namespace thermocell;

namespace {

struct Run {
  int exit_code = -1;
  std::string out;
};

// Runs a command with stderr folded into the captured output.
Run run(const std::string& command) {
  Run r;
  FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  REQUIRE(pipe != nullptr);
  std::array<char, 4096> buffer{};
  while (std::fgets(buffer.data(), buffer.size(), pipe) != nullptr) r.out += buffer.data();
  const int status = ::pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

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
