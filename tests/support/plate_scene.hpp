#pragma once

#include <opencv2/core.hpp>

#include "config/load.hpp"
#include "config/plan.hpp"
#include "reconstruction/geometry/frames.hpp"
#include "tests/support/field_render.hpp"
#include "reconstruction/spots/spots.hpp"
#include "config/scene.hpp"
#include "tests/support/temp_dir.hpp"

// A scene no shipped file describes: a flat CFRP plate (240 x 120 mm) with three
// 16 mm air gaps at 0.4, 1.0 and 3.5 mm along y = 10, the thesis camera.
namespace thermocell::test {

inline config::SceneConfig plate_scene() {
  config::SceneConfig s;
  s.name = "three air gaps";
  s.seed = 5;
  s.part.kind = config::PartConfig::Kind::FlatPlate;
  s.part.length_mm = 240;
  s.part.width_mm = 120;
  s.part.vertex_spacing_mm = 2;
  s.material = {"CFRP", 0.4, 0.6, 5.0, 0.92, 1.0, Eigen::Vector3d::UnitX()};
  const double depths[] = {0.4, 1.0, 3.5};
  for (int i = 0; i < 3; ++i) {
    config::PlantedDefect d;
    d.id = "D" + std::to_string(i + 1);
    d.shape = config::PlantedDefect::Shape::Circle;
    d.size_mm = 16;
    d.center_in_part = Eigen::Vector3d(-55 + 55 * i, 10, 0);
    d.depth_mm = depths[i];
    d.kind = config::PlantedDefect::Kind::AirGap;
    s.defects.push_back(d);
  }
  s.camera.true_intrinsics = config::load_intrinsics(test::source_dir() / "config/calibration/thesis-camera.yaml");
  s.camera.netd_mk = 22;
  s.camera.bits = 14;
  s.camera.counts_per_kelvin = 100;
  s.lamps.irradiance_w_m2 = 1500;
  s.lamps.edge_falloff = 0.25;
  return s;
}

// The seed thesis' hand-eye calibration at 550 mm (ARCHITECTURE.md).
inline Rigid3d thesis_flange_from_cam() { return from_kuka({17.711, 38.240, 705.076, 150.584, -0.236, -35.485}); }

// Fields over the plate scene: the camera 550 mm above each centre looking down,
// reference points at `offsets` from the centre, ids from `first_id`, one lock-in step.
inline config::PlanConfig plate_plan(const std::vector<Eigen::Vector3d>& centres, const std::vector<Eigen::Vector3d>& offsets,
                                     const config::LockInStep& step, int first_id = 1, int frames_per_point = 1) {
  config::PlanConfig plan;
  plan.name = "plate";
  plan.material = "CFRP";
  plan.diffusivity_mm2_s = 0.4;  // required, as a plan file requires it
  plan.pose_method = config::PoseMethod::Pnp;
  plan.excitation = {40, 50};
  plan.lockin = {step};
  plan.frames_per_reference_point = frames_per_point;
  for (std::size_t i = 0; i < centres.size(); ++i) {
    config::FieldPlan field;
    field.id = first_id + static_cast<int>(i);
    field.base_from_cam = camera_above(centres[i], 550).inverse();
    for (const auto& d : offsets) field.reference_points_in_part.push_back(centres[i] + d);
    plan.fields.push_back(field);
  }
  return plan;
}

// A rendered laser mark, searched around where the truth says it is.
inline SpotDetection detect_near(const cv::Mat& frame, const Eigen::Vector2d& truth_px, double radius_px = 25) {
  SpotOptions options;
  options.predicted_px = truth_px;
  options.search_radius_px = radius_px;
  return detect_spot(frame, cv::Mat(), options);
}

}  // namespace thermocell::test
