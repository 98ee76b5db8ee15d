#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>

#include "reconstruction/mesh/mesh.hpp"
#include "reconstruction/pipeline/pipeline.hpp"
#include "tests/support/field_render.hpp"
#include "tests/support/synthetic.hpp"
#include "tests/support/temp_dir.hpp"

using namespace thermocell;

namespace {

const Eigen::Vector3d kDisc(30, 10, 0);

// A field held in memory, as the POD study makes them: a camera 550 mm above x, a
// sound phase of -0.5 rad with a dark disc of 8 mm radius at kDisc, and the field's
// own phase reference error `offset_rad` on every pixel (each lock-in run has its own).
FieldInput rendered_field(int id, double x, float offset_rad) {
  FieldInput in;
  in.robot.field_id = id;
  in.robot.cam_from_part = test::camera_above({x, 0, 0}, 550);
  in.truth = in.robot.cam_from_part;
  const CameraIntrinsics camera = test::thesis_camera();
  const auto phase = [offset_rad](const Eigen::Vector3d& p) {
    return static_cast<float>(-0.5 - ((p - kDisc).norm() < 8 ? 0.1 : 0.0)) + offset_rad;
  };
  const auto amplitude = [](const Eigen::Vector3d&) { return 12.0f; };
  in.images.field_id = id;
  in.images.layers.push_back({0.1, test::render_field(camera, in.robot.cam_from_part, test::hit_plate, amplitude),
                              test::render_field(camera, in.robot.cam_from_part, test::hit_plate, phase)});
  return in;
}

PipelineSettings plate_settings() {
  PipelineSettings s;
  s.pose_method = PoseMethod::Robot;
  s.frequencies_hz = {0.1};
  s.laminate = {0, 0.6, 0.4};
  return s;
}

}  // namespace

TEST_CASE("The pipeline refers each field's phase to its own sound area, so seams make no defects", "[pipeline]") {
  ReconstructionPipeline pipeline(make_flat_plate(290, 130, 2), test::thesis_camera(), plate_settings());
  // The seam between the two falls at x = 10 mm, inside a cell of the defect
  // detector's background grid (texture.cpp local_background), where a step shows.
  const FieldReconstruction a = pipeline.add_field(rendered_field(1, -50, 0.3f));
  const FieldReconstruction b = pipeline.add_field(rendered_field(2, 70, -0.2f));
  REQUIRE(a.ok);
  REQUIRE(b.ok);
  REQUIRE(a.phase_offset_rad.size() == 1);
  REQUIRE(b.phase_offset_rad.size() == 1);
  // The 0.5 rad between the two runs.
  CHECK(a.phase_offset_rad[0].second - b.phase_offset_rad[0].second == Approx(0.5).margin(1e-4));
  // The robot pose is the truth here: no mapping error.
  REQUIRE(a.error_vs_truth);
  CHECK(a.error_vs_truth->max_mm < 1e-6);
  const ReconstructionSummary summary = pipeline.finish();
  CHECK(summary.fields.size() == 2);
  // Without the referencing, the 0.5 rad step along the seam is a defect of its own
  // (or swallows the disc).
  REQUIRE(summary.defects.size() == 1);
  CHECK((summary.defects[0].centroid_in_part - kDisc).head<2>().norm() < 1.0);
  CHECK(summary.defects[0].area_mm2 < 2 * M_PI * 8 * 8);
  CHECK(summary.depths.size() == summary.defects.size());
}

TEST_CASE("The pipeline's model does not depend on the order its workers stitch the fields in", "[pipeline]") {
  const Mesh plate = make_flat_plate(290, 130, 2);
  ReconstructionPipeline forward(plate, test::thesis_camera(), plate_settings());
  ReconstructionPipeline backward(plate, test::thesis_camera(), plate_settings());
  for (const auto& [id, x, offset] : {std::tuple{1, -60.0, 0.3f}, std::tuple{2, 0.0, 0.1f}, std::tuple{3, 60.0, -0.2f}}) {
    REQUIRE(forward.add_field(rendered_field(id, x, offset)).ok);
  }
  for (const auto& [id, x, offset] : {std::tuple{3, 60.0, -0.2f}, std::tuple{2, 0.0, 0.1f}, std::tuple{1, -60.0, 0.3f}}) {
    REQUIRE(backward.add_field(rendered_field(id, x, offset)).ok);
  }
  const ReconstructionSummary f = forward.finish();
  const ReconstructionSummary b = backward.finish();
  REQUIRE(f.layers.size() == 1);
  REQUIRE(b.layers.size() == 1);
  const std::vector<float>& pf = f.layers[0].values->phase;
  const std::vector<float>& pb = b.layers[0].values->phase;
  REQUIRE(pf.size() == pb.size());
  std::size_t differ = 0, seen = 0;
  for (std::size_t v = 0; v < pf.size(); ++v) {
    if (std::isnan(pf[v]) && std::isnan(pb[v])) continue;
    ++seen;
    differ += pf[v] == pb[v] ? 0 : 1;
  }
  CHECK(seen > pf.size() / 2);
  CHECK(differ == 0);
  REQUIRE(f.defects.size() == b.defects.size());
  for (std::size_t i = 0; i < f.defects.size(); ++i) CHECK(f.defects[i].centroid_in_part == b.defects[i].centroid_in_part);
  // In field-id order whatever the order they came in.
  REQUIRE(b.fields.size() == 3);
  CHECK(b.fields[0].field_id == 1);
  CHECK(b.fields[2].field_id == 3);
}

TEST_CASE("The pipeline falls back to the robot pose without spots, and names a field folder it cannot read", "[pipeline]") {
  PipelineSettings settings = plate_settings();
  settings.pose_method = PoseMethod::Pnp;
  ReconstructionPipeline pipeline(make_flat_plate(290, 130, 2), test::thesis_camera(), settings);
  const FieldReconstruction r = pipeline.add_field(rendered_field(1, 0, 0));
  CHECK(r.ok);
  CHECK(r.method == PoseMethod::Robot);
  CHECK_FALSE(r.problem.empty());

  test::TempDir dir;
  std::filesystem::create_directories(dir.path() / "7");
  const FieldReconstruction missing = pipeline.add_field(dir.path() / "7");
  CHECK_FALSE(missing.ok);
  CHECK(missing.field_id == 7);
  CHECK_THAT(missing.problem, Catch::Contains((dir.path() / "7").string()));
  CHECK(pipeline.fields_reconstructed() == 2);

  PipelineSettings bad = plate_settings();
  bad.frequencies_hz = {};
  CHECK_THROWS_WITH(ReconstructionPipeline(make_flat_plate(10, 10, 2), test::thesis_camera(), bad),
                    Catch::Contains("no lock-in frequency"));
}
