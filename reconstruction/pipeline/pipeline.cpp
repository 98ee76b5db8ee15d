#include "reconstruction/pipeline/pipeline.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "core/logging.hpp"

namespace thermocell {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

json to_json(const MappingError& e) { return {{"mean_mm", e.mean_mm}, {"max_mm", e.max_mm}}; }

void PipelineSettings::check() const {
  if (frequencies_hz.empty()) throw std::invalid_argument("reconstruction: no lock-in frequency to build layers of");
  for (const double f : frequencies_hz) {
    if (!(f > 0)) throw std::invalid_argument(fmt::format("reconstruction: lock-in frequency {} Hz is not positive", f));
  }
  if (!(laminate.diffusivity_mm2_s > 0)) {
    throw std::invalid_argument(fmt::format("reconstruction: diffusivity {} mm^2/s is not positive", laminate.diffusivity_mm2_s));
  }
  if (laminate.thickness_mm < 0) {
    throw std::invalid_argument(fmt::format("reconstruction: thickness {} mm is negative", laminate.thickness_mm));
  }
  if (!(in_plane_anisotropy > 0)) {
    throw std::invalid_argument(fmt::format("reconstruction: in-plane anisotropy {} is not positive", in_plane_anisotropy));
  }
}

FieldInput read_field_input(const fs::path& dir) {
  FieldInput in;
  in.robot = read_robot_pose(dir);
  in.spots = read_spots(dir);
  in.truth = read_truth(dir);
  in.images = read_field(dir);
  return in;
}

std::optional<DepthEstimate> estimate_depth(const PipelineSettings& settings, const std::vector<TomographyLayer>& layers,
                                            const std::vector<double>& layer_threshold_rad, const Defect& d) {
  std::vector<double> frequencies, sigmas;
  for (std::size_t i = 0; i < layers.size(); ++i) {
    frequencies.push_back(layers[i].frequency_hz);
    sigmas.push_back((i < layer_threshold_rad.size() ? layer_threshold_rad[i] : DefectOptions{}.min_contrast_rad) / 5);
  }
  const double lowest = frequencies.empty() ? 0 : *std::min_element(frequencies.begin(), frequencies.end());
  const Laminate& plan = settings.laminate;
  if (lowest <= 0 || plan.diffusivity_mm2_s <= 0 || d.core_contrast_rad.size() != frequencies.size()) return std::nullopt;
  const double thickness = thickness_or_thick_mm(plan.thickness_mm, plan.diffusivity_mm2_s, lowest);
  const DepthEstimate e = invert_depth({thickness, plan.conductivity_w_mk, plan.diffusivity_mm2_s}, frequencies, d.core_contrast_rad,
                                       sigmas, {d.outline_diameter_mm, settings.in_plane_anisotropy});
  if (!e.valid) return std::nullopt;
  return e;
}

ReconstructionPipeline::ReconstructionPipeline(Mesh mesh, CameraIntrinsics intrinsics, PipelineSettings settings)
    : mesh_(std::move(mesh)),
      index_(mesh_),
      intrinsics_(std::move(intrinsics)),
      settings_((settings.check(), std::move(settings))),
      model_(mesh_, settings_.frequencies_hz, settings_.stitch) {}

std::size_t ReconstructionPipeline::fields_reconstructed() const {
  const std::lock_guard lock(mutex_);
  return fields_.size();
}

FieldReconstruction ReconstructionPipeline::add_field(const fs::path& dir, const Stitched& stitched) {
  FieldReconstruction r;
  FieldInput field;
  try {
    field = read_field_input(dir);
  } catch (const std::exception& e) {
    r.problem = e.what();
    logging::get("reconstruction")->error("{}: not reconstructed: {}; its measured data stays in the folder", dir.string(), e.what());
    // The folder's name is its field id (field_io.hpp).
    try {
      r.field_id = std::stoi(dir.filename().string());
    } catch (const std::exception&) {
      r.field_id = -1;
    }
    const std::lock_guard lock(mutex_);
    fields_[r.field_id] = r;
    return r;
  }
  reconstruct(field, r, &dir, stitched);
  return r;
}

FieldReconstruction ReconstructionPipeline::add_field(FieldInput field, const Stitched& stitched) {
  FieldReconstruction r;
  reconstruct(field, r, nullptr, stitched);
  return r;
}

void ReconstructionPipeline::reconstruct(FieldInput& field, FieldReconstruction& r, const fs::path* dir, const Stitched& stitched) {
  const auto start = std::chrono::steady_clock::now();
  const auto log = logging::get("reconstruction");
  r.field_id = field.robot.field_id;
  try {
    r.cam_from_part_robot = field.robot.cam_from_part;
    std::vector<PnpCorrespondence> correspondences;
    std::vector<Eigen::Vector3d> reference_points;
    for (const SpotRecord& s : field.spots) {
      reference_points.push_back(s.point_in_part);
      ++r.spots_total;
      if (!s.found) continue;
      ++r.spots_found;
      correspondences.push_back({s.index, s.point_in_part, s.pixel});
    }
    PoseSelection chosen = select_pose(settings_.pose_method, intrinsics_, r.cam_from_part_robot, correspondences, reference_points);
    r.method = chosen.method;
    r.cam_from_part = chosen.cam_from_part;
    r.pnp = std::move(chosen.pnp);
    r.robot_vs_pnp = chosen.robot_vs_pnp;
    r.problem = std::move(chosen.problem);
    // With the robot method no point is projected: the plan's points stand in.
    if (reference_points.empty()) {
      if (const auto planned = settings_.plan_reference_points.find(r.field_id); planned != settings_.plan_reference_points.end()) {
        reference_points = planned->second;
      }
    }
    reference_points = evaluation_points(reference_points, mesh_, r.cam_from_part_robot);
    if (field.truth) {
      r.error_vs_truth = mapping_error(*field.truth, r.cam_from_part, reference_points);
      r.robot_vs_truth = mapping_error(*field.truth, r.cam_from_part_robot, reference_points);
    }
    // A resumed job leaves the fields it reconstructed before untouched: the same
    // inputs give the same pose.
    if (dir != nullptr && settings_.write_poses && !pose_reconstructed(*dir)) write_pose(*dir, pose_document(r));

    FieldData& data = field.images;
    data.field_id = r.field_id;
    data.camera = ViewCamera{intrinsics_, r.cam_from_part};
    r.unmodulated_pixels = repair_unmodulated_pixels(data);
    FieldProjector projector(mesh_, index_);
    const auto visible = projector.visible_vertices(data.camera);
    r.visible_vertices = visible.size();
    // Stitched with each field's phase referred to its own sound area; the files keep the raw phase.
    for (LayerImages& layer : data.layers) {
      if (const auto offset = reference_phase(layer.phase, visible)) r.phase_offset_rad.emplace_back(layer.frequency_hz, *offset);
    }
    r.ok = true;
    const std::lock_guard lock(mutex_);
    model_.add_field(data, visible);
    r.seconds = seconds_since(start);
    fields_[r.field_id] = r;
    if (stitched) stitched(model_, data);
  } catch (const std::exception& e) {
    r.ok = false;
    r.problem = e.what();
    r.seconds = seconds_since(start);
    log->error("field {}: not reconstructed: {}; its measured data stays in the folder", r.field_id, e.what());
    const std::lock_guard lock(mutex_);
    fields_[r.field_id] = r;
    return;
  }
  log->info("field {}: {} pose{}, {} vertices textured", r.field_id, to_string(r.method),
            r.pnp && r.pnp->ok ? fmt::format(" (PnP {:.2f} px, est. {:.2f} mm)", r.pnp->rms_px, r.pnp->est_error_mm) : "",
            r.visible_vertices);
  if (!r.problem.empty()) log->warn("field {}: {}", r.field_id, r.problem);
}

json ReconstructionPipeline::pose_document(const FieldReconstruction& r) const {
  json pose = pose_json(r.field_id, ViewCamera{intrinsics_, r.cam_from_part});
  pose["method"] = std::string(to_string(r.method));
  pose["cam_from_part_robot"] = matrix_json(r.cam_from_part_robot);
  if (r.pnp && r.pnp->ok) {
    pose["pnp"] = {{"cam_from_part", matrix_json(r.pnp->cam_from_part)}, {"solver", std::string(to_string(r.pnp->method))},
                   {"rms_px", r.pnp->rms_px}, {"est_error_mm", r.pnp->est_error_mm}, {"outliers", r.pnp->outliers.size()}};
  }
  if (r.robot_vs_pnp) pose["robot_vs_pnp"] = to_json(*r.robot_vs_pnp);
  if (!r.problem.empty()) pose["problem"] = r.problem;
  return pose;
}

ReconstructionSummary ReconstructionPipeline::finish() {
  const auto start = std::chrono::steady_clock::now();
  ReconstructionSummary summary;
  const std::lock_guard lock(mutex_);
  for (const auto& [id, f] : fields_) summary.fields.push_back(f);
  model_.finish();
  summary.layers = build_tomography(mesh_, model_, settings_.laminate.diffusivity_mm2_s);
  const auto areas = vertex_areas(mesh_);
  summary.defects = detect_defects(mesh_, vertex_adjacency(mesh_), areas, model_, summary.layers, settings_.defects,
                                   &summary.layer_threshold_rad);
  for (const Defect& d : summary.defects) {
    summary.depths.push_back(estimate_depth(settings_, summary.layers, summary.layer_threshold_rad, d));
  }
  summary.coverage = model_.coverage(areas);
  if (!settings_.projectors.empty()) {
    const ReachModel reach(mesh_);
    for (const Defect& d : summary.defects) {
      const FigureReach r = figure_reach(reach, settings_.projectors, d.outline_in_part);
      summary.outline_reach.push_back({r.site ? settings_.projectors[*r.site].name : "", r.problem});
    }
  }
  summary.finish_seconds = seconds_since(start);
  return summary;
}

void ReconstructionPipeline::write_model(const fs::path& model_dir, ReconstructionSummary& summary) const {
  const auto start = std::chrono::steady_clock::now();
  const std::lock_guard lock(mutex_);
  const ModelFiles files = thermocell::write_model(model_dir, mesh_, model_, summary.layers, settings_.overlays, summary.defects);
  summary.files = files.layers;
  summary.files.insert(summary.files.end(), files.overviews.begin(), files.overviews.end());
  summary.legends = files.legends;
  summary.files.push_back(files.vrml);
  summary.files.push_back(files.glb);
  summary.files.push_back(files.coverage);  // each file and its folder entry synced by write_atomically
  summary.finish_seconds += seconds_since(start);
}

}  // namespace thermocell
