#pragma once

#include <boost/asio/thread_pool.hpp>

#include <atomic>
#include <condition_variable>
#include <filesystem>
#include <functional>
#include <future>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "config/plan.hpp"
#include "controller/web_board.hpp"
#include "core/fault.hpp"
#include "reconstruction/camera.hpp"
#include "reconstruction/mesh.hpp"
#include "reconstruction/model_export.hpp"
#include "reconstruction/pnp.hpp"
#include "reconstruction/pose_selection.hpp"
#include "reconstruction/projection.hpp"
#include "reconstruction/projector_reach.hpp"
#include "reconstruction/texture.hpp"

// The reconstruction core of a job, on worker threads (ARCHITECTURE.md "One field,
// end to end", steps 5 and 6). The sequencer hands it each field's folder once the
// field is journaled complete and never waits for it; at Completing the job waits
// for the last field, then the layers, the defects and the model files are built.
//
// Each field is read back from its folder, so a resumed job reconstructs its
// earlier fields exactly like new ones:
//   robot_pose.json   the camera pose from the robot's actual pose and the calibration
//   spots.json        the laser spots found
//   truth.json        dry runs only: the simulator's true camera pose
// The worker chooses the pose the plan asks for, writes it to pose.json (with both
// poses and their disagreement) and textures the part with the field's images.
namespace thermocell::controller {

// {"mean_mm": ..., "max_mm": ...}, as pose.json and report.json write it.
nlohmann::json to_json(const MappingError& e);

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
  // Per defect, the cell projector that reaches its whole outline (thermocellctl
  // project), or why none does; empty when the pool was given no projectors.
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

class ReconstructionPool {
 public:
  // `make_mesh`: the part's surface in part coordinates, built on the first worker
  // (0.8 s for the 1.6 M vertices of a fuselage panel, longer from a file: the event
  // loop must not wait for it); every task waits for it. If it throws,
  // `on_mesh_failure` runs on that worker with the reason, and every field and the
  // model fail with it, their measured data kept. `threads` workers.
  ReconstructionPool(const config::PlanConfig& plan, std::function<Mesh()> make_mesh, CameraIntrinsics intrinsics, int threads,
                     std::function<void(const std::string&)> on_mesh_failure = nullptr);
  ~ReconstructionPool();
  ReconstructionPool(const ReconstructionPool&) = delete;
  ReconstructionPool& operator=(const ReconstructionPool&) = delete;

  // The cell's projectors, to say which draws each defect's outline; before finish().
  void set_projectors(std::vector<ProjectorSite> sites) { projectors_ = std::move(sites); }
  // The live page's model (web_board.hpp): after each field, the stitched layers so
  // far, colour-mapped, and the field's images, handed to `sink` on the worker.
  // Before the first add_field.
  void set_preview_sink(std::string job, std::function<void(std::shared_ptr<const ModelPreview>)> sink) {
    preview_job_ = std::move(job);
    preview_sink_ = std::move(sink);
  }
  // Queues the field folder; returns at once.
  void add_field(const std::filesystem::path& field_dir);
  // The summary, or why there is none: a Storage fault when the model's files could
  // not be written (a full disk: resume once there is space), a Reconstruction fault
  // when it could not be computed.
  using BuildDone = std::function<void(std::optional<ReconstructionSummary>, std::optional<Fault>)>;
  // After the last add_field: waits for the fields on the workers, then builds the
  // layers, detects the defects and writes the model into `model_dir`. `done` runs
  // on a worker thread.
  void finish(const std::filesystem::path& model_dir, BuildDone done);
  // Without the lock, which the model build holds for seconds: the loop's status asks.
  std::size_t fields_reconstructed() const { return reconstructed_.load(std::memory_order_relaxed); }
  // Meshed, no field queued and no build running: destroying the pool then waits for nothing.
  bool idle() const;

 private:
  void reconstruct(const std::filesystem::path& field_dir);
  static nlohmann::json pose_document(const FieldReconstruction& r, const ViewCamera& camera);
  void texture(const std::filesystem::path& field_dir, const ViewCamera& camera, FieldReconstruction& r);
  void build(const std::filesystem::path& model_dir, const BuildDone& done);
  // Outside mutex_: the layers' phases copied under it after the field went in.
  // `fields_in`: how many fields the model held when the phases were copied.
  void publish_preview(const FieldData& field, std::vector<std::vector<float>> phases, std::size_t fields_in);

  struct Surface {
    Surface(Mesh m, const std::vector<double>& frequencies)
        : mesh(std::move(m)), index(mesh), model(mesh, frequencies, StitchPolicy::BestView) {}
    Mesh mesh;
    MeshIndex index;
    TexturedModel model;  // under mutex_
  };
  // Waits for the mesh; throws its error.
  Surface& surface();

  config::PlanConfig plan_;
  CameraIntrinsics intrinsics_;
  std::vector<double> frequencies_;
  std::unique_ptr<Surface> surface_;  // set once by the first task, before surface_ready_
  std::shared_future<void> surface_ready_;

  mutable std::mutex mutex_;
  std::map<int, FieldReconstruction> fields_;
  // Changed under mutex_, atomic so that idle() needs no lock: the model build holds
  // mutex_ for seconds, and the loop asks idle() at the next Start.
  std::atomic<std::size_t> pending_{0};
  std::vector<ProjectorSite> projectors_;
  std::function<void()> after_last_;  // finish() waiting for pending_ to reach 0
  std::atomic<bool> building_{false};  // from finish() until its `done` returned
  std::atomic<std::size_t> reconstructed_{0};
  std::string preview_job_;
  std::function<void(std::shared_ptr<const ModelPreview>)> preview_sink_;
  std::size_t preview_fields_ = 0;  // under mutex_: fields in the model when its phases were last copied
  std::mutex preview_mutex_;  // one preview handed over at a time, never an older after a newer
  std::size_t published_fields_ = 0;
  std::shared_ptr<const std::string> preview_mesh_;
  boost::asio::thread_pool pool_;
};

}  // namespace thermocell::controller
