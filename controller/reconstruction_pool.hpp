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

#include "controller/web_board.hpp"
#include "core/fault.hpp"
#include "reconstruction/camera/camera.hpp"
#include "reconstruction/mesh/mesh.hpp"
#include "reconstruction/pipeline/pipeline.hpp"

// The reconstruction core of a job on worker threads: it schedules the one pipeline
// (reconstruction/pipeline) that thermocell-recon and the POD study run too. The
// sequencer hands it each field's folder once the field is journaled complete and
// never waits for it; at Completing the job waits for the last field, then the
// layers, the defects and the model files are built.
//
// Each field is read back from its folder, so a resumed job reconstructs its
// earlier fields exactly like new ones; the pipeline writes the pose it chose into
// the field's pose.json.
namespace thermocell::controller {

class ReconstructionPool {
 public:
  // `make_mesh`: the part's surface in part coordinates, built on the first worker
  // (0.8 s for the 1.6 M vertices of a fuselage panel, longer from a file: the event
  // loop must not wait for it); every task waits for it. If it throws,
  // `on_mesh_failure` runs on that worker with the reason, and every field and the
  // model fail with it, their measured data kept. `threads` workers.
  // `settings` (config::pipeline_settings) with the cell's projectors, which say who
  // draws each defect's outline.
  ReconstructionPool(PipelineSettings settings, std::function<Mesh()> make_mesh, CameraIntrinsics intrinsics, int threads,
                     std::function<void(const std::string&)> on_mesh_failure = nullptr);
  ~ReconstructionPool();
  ReconstructionPool(const ReconstructionPool&) = delete;
  ReconstructionPool& operator=(const ReconstructionPool&) = delete;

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
  // Outside the pipeline's lock: the layers' phases copied under it after the field
  // went in. `fields_in`: how many fields the model held when the phases were copied.
  void publish_preview(const FieldData& field, std::vector<std::vector<float>> phases, std::size_t fields_in);
  void reconstruct(const std::filesystem::path& field_dir);
  void build(const std::filesystem::path& model_dir, const BuildDone& done);
  // Waits for the mesh; throws its error.
  ReconstructionPipeline& pipeline();

  double diffusivity_mm2_s_;
  std::vector<double> frequencies_;
  std::unique_ptr<ReconstructionPipeline> pipeline_;  // set once by the first task, before pipeline_ready_
  std::shared_future<void> pipeline_ready_;

  mutable std::mutex mutex_;
  // Changed under mutex_, atomic so that idle() needs no lock: the model build holds
  // the pipeline for seconds, and the loop asks idle() at the next Start.
  std::atomic<std::size_t> pending_{0};
  std::function<void()> after_last_;  // finish() waiting for pending_ to reach 0
  std::atomic<bool> building_{false};  // from finish() until its `done` returned
  std::atomic<std::size_t> reconstructed_{0};
  std::string preview_job_;
  std::function<void(std::shared_ptr<const ModelPreview>)> preview_sink_;
  std::size_t preview_fields_ = 0;  // under the pipeline's lock: fields in the model when its phases were last copied
  std::mutex preview_mutex_;  // one preview handed over at a time, never an older after a newer
  std::size_t published_fields_ = 0;
  std::shared_ptr<const std::string> preview_mesh_;
  boost::asio::thread_pool pool_;
};

}  // namespace thermocell::controller
