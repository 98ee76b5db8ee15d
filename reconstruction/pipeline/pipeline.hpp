#pragma once

#include <nlohmann/json.hpp>

#include <Eigen/Core>
#include <filesystem>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "reconstruction/camera/camera.hpp"
#include "reconstruction/pipeline/field_io.hpp"
#include "reconstruction/mesh/mesh.hpp"
#include "reconstruction/model/model_export.hpp"
#include "reconstruction/mesh/overlay.hpp"
#include "reconstruction/camera/pnp.hpp"
#include "reconstruction/camera/pose_selection.hpp"
#include "reconstruction/camera/projection.hpp"
#include "reconstruction/plan/projector_reach.hpp"
#include "reconstruction/model/texture.hpp"
#include "reconstruction/model/thermal.hpp"

// The one reconstruction of a job (ARCHITECTURE.md "One field, end to end", steps 5
// and 6): from a job's stored fields, or fields held in memory, to everything the
// report and the model files need. The daemon's worker pool schedules it field by
// field and at the end; thermocell-recon re-processes a stored job with it; the POD
// study feeds it rendered fields. Whoever calls it gets the same result for the same
// fields: what the cell finds is what the offline tools find.
//
// Per field: the pose the plan asks for (or the robot's, saying why), the stuck and
// dead pixels repaired, each layer's phase referred to the field's own sound area,
// the images stitched onto the part. At the end: the tomography layers, the defects
// with their depths, the coverage, which projector draws each defect's outline.
namespace thermocell {

// {"mean_mm": ..., "max_mm": ...}, as pose.json and report.json write it.
nlohmann::json to_json(const MappingError& e);

// What a plan sets of the reconstruction (config::pipeline_settings builds it from
// a plan, so that this layer needs no configuration of its own).
struct PipelineSettings {
  PoseMethod pose_method = PoseMethod::Pnp;
  std::vector<double> frequencies_hz;  // the lock-in layers, in the plan's order
  StitchPolicy stitch = StitchPolicy::BestView;
  Laminate laminate;                   // thickness 0: unknown, taken as thick
  double in_plane_anisotropy = 1;
  // Per field id, the plan's reference points: where a field's mapping errors are
  // measured when no point was projected (the robot method).
  std::map<int, std::vector<Eigen::Vector3d>> plan_reference_points;
  std::vector<Overlay> overlays;       // laid over the model files
  std::vector<ProjectorSite> projectors;  // which draws each defect's outline; none: not asked
  DefectOptions defects;
  // Replace a stored field's pose.json with the pose chosen (the daemon does, once
  // per field; a re-processing of a stored job leaves the job as it is).
  bool write_poses = false;
  // Throws std::invalid_argument naming the setting.
  void check() const;
};

// One measured field, as its folder holds it (field_io.hpp) or as a study renders it.
struct FieldInput {
  RobotPoseRecord robot;               // its field_id is the field's
  std::vector<SpotRecord> spots;       // empty with the robot method
  std::optional<Rigid3d> truth;        // dry runs and studies: the true camera pose
  FieldData images;                    // amplitude and phase per frequency; its camera is replaced by the pose chosen
};
// Throws std::runtime_error naming the file and what is wrong.
FieldInput read_field_input(const std::filesystem::path& field_dir);

// What one field's reconstruction found, for the report.
struct FieldReconstruction {
  int field_id = 0;
  bool ok = false;
  std::string problem;           // why the field is not in the model, or why its pose fell back
  PoseMethod method = PoseMethod::Robot;  // the pose actually used
  Rigid3d cam_from_part;         // used
  Rigid3d cam_from_part_robot;
  std::optional<PnpResult> pnp;  // when spots were there to solve
  int spots_found = 0;
  int spots_total = 0;
  std::optional<MappingError> robot_vs_pnp;   // the cell's health figure
  std::optional<MappingError> error_vs_truth;  // dry runs: the used pose against the simulator's truth
  std::optional<MappingError> robot_vs_truth;
  std::size_t visible_vertices = 0;
  int unmodulated_pixels = 0;  // stuck or dead detector pixels replaced by their neighbours
  // Per lock-in frequency, the median phase of the part the field sees (removed
  // before stitching); its spread over the fields is the lamps' phase reference error.
  std::vector<std::pair<double, float>> phase_offset_rad;
  double seconds = 0;  // worker time for this field
};

struct ReconstructionSummary {
  std::vector<FieldReconstruction> fields;  // in field-id order
  std::vector<TomographyLayer> layers;
  std::vector<double> layer_threshold_rad;  // per layer: the defect threshold its noise set
  std::vector<Defect> defects;
  // Per defect, its depth inverted from its core contrasts (thermal.hpp invert_depth),
  // nothing where the layers do not allow it.
  std::vector<std::optional<DepthEstimate>> depths;
  // Per defect, the cell projector that reaches its whole outline (thermocellctl
  // project), or why none does; empty when the settings name no projectors.
  struct OutlineReach {
    std::string projector;
    std::string problem;
  };
  std::vector<OutlineReach> outline_reach;
  Coverage coverage;
  std::vector<LayerLegend> legends;  // per layer: its colour map and seam step
  std::vector<std::filesystem::path> files;
  double finish_seconds = 0;  // layers, defects and model files after the last field
};

// Each defect's depth in millimetres, inverted from its core contrast on every layer
// through the layered 1D model with the lateral heat flow at its centre, its
// diameter fitted within its outline's; a layer's noise sigma is a fifth of its
// detection threshold. Nothing when the layers and the defect do not match.
std::optional<DepthEstimate> estimate_depth(const PipelineSettings& settings, const std::vector<TomographyLayer>& layers,
                                            const std::vector<double>& layer_threshold_rad, const Defect& defect);

class ReconstructionPipeline {
 public:
  ReconstructionPipeline(Mesh mesh, CameraIntrinsics intrinsics, PipelineSettings settings);
  ReconstructionPipeline(const ReconstructionPipeline&) = delete;
  ReconstructionPipeline& operator=(const ReconstructionPipeline&) = delete;

  // Runs under the model's lock right after a field went in: what the live page
  // copies of the model so far.
  using Stitched = std::function<void(const TexturedModel& model, const FieldData& field)>;

  // One field. Safe to call from several threads at once: the pose and the
  // projection run in parallel, the stitching one field at a time, and the model
  // does not depend on the order the fields come in (the best view of a vertex wins).
  // Never throws: a field that cannot be reconstructed comes back with ok false and
  // the reason in `problem`.
  FieldReconstruction add_field(FieldInput field, const Stitched& stitched = nullptr);
  // The same from the field's folder; a folder that cannot be read names the file.
  FieldReconstruction add_field(const std::filesystem::path& field_dir, const Stitched& stitched = nullptr);

  // After the last field: the layers, the defects and their depths, the coverage,
  // the outlines' projectors. Throws when it cannot be computed. The summary's
  // layers point into this pipeline's model: it must outlive their use.
  ReconstructionSummary finish();
  // The model files into `model_dir` (ARCHITECTURE.md "Job directory"); fills the
  // summary's files and legends. Throws when a file cannot be written.
  void write_model(const std::filesystem::path& model_dir, ReconstructionSummary& summary) const;

  const Mesh& mesh() const { return mesh_; }
  const PipelineSettings& settings() const { return settings_; }
  const CameraIntrinsics& intrinsics() const { return intrinsics_; }
  std::size_t fields_reconstructed() const;

  // pose.json's document for a reconstructed field: its pose, the method, the PnP
  // result and the robot's disagreement.
  nlohmann::json pose_document(const FieldReconstruction& r) const;

 private:
  void reconstruct(FieldInput& field, FieldReconstruction& r, const std::filesystem::path* dir, const Stitched& stitched);

  Mesh mesh_;
  MeshIndex index_;
  CameraIntrinsics intrinsics_;
  PipelineSettings settings_;
  mutable std::mutex mutex_;
  TexturedModel model_;                     // under mutex_
  std::map<int, FieldReconstruction> fields_;  // under mutex_
};

}  // namespace thermocell
