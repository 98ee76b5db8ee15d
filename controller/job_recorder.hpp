#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/thread_pool.hpp>

#include <chrono>
#include <functional>
#include <memory>
#include <optional>

#include <nlohmann/json.hpp>

#include "config/plan.hpp"
#include "config/scene.hpp"
#include "controller/job_store.hpp"
#include "controller/reconstruction_pool.hpp"
#include "reconstruction/camera/camera.hpp"
#include "sequencer/sequencer.hpp"

// The sequencer's JobRecorder over a job folder: a measured field becomes
// fields/<n>/ (amplitude_<f>.tiff, phase_<f>.tiff, pose.json as the texturing reads
// them, robot_pose.json, spots.json, and truth.json in dry runs), every file synced,
// and only then its "field_complete" journal record. Then the field goes to the
// reconstruction, which replaces pose.json with the pose the plan asks for. At the
// end the reconstruction builds the model and the recorder writes report.json.
namespace thermocell::controller {

struct RecorderOptions {
  CameraIntrinsics intrinsics;
  // Null: measurement only (no model, no report).
  ReconstructionPool* reconstruction = nullptr;
  const config::PlanConfig* plan = nullptr;
  // Where the completion of finish() runs (the sequencer's loop); needed with a reconstruction.
  boost::asio::io_context* io = nullptr;
  // Dry runs: the simulator's true camera pose during the field, and its scene.
  std::function<std::optional<Rigid3d>(const sequencer::FieldResult&)> true_cam_from_part;
  const config::SceneConfig* truth = nullptr;
  // Called on the loop at Completing, for report.json.
  std::function<nlohmann::json()> device_statistics;
  // Called on the loop at Completing: the cell, its devices and calibration files.
  std::function<nlohmann::json()> setup;
  // report.html's 3D view inlines three.js from here (libjs-three); report.pdf is
  // printed after the job completes when `report_pdf`.
  std::filesystem::path three_js = "/usr/share/javascript/three";
  bool report_pdf = false;
  // storage.min_free_gb: below it in the job's folder, no field is measured.
  double min_free_gb = 0;
};

// Why the folder `dir` has too little space for another field, or nothing.
std::optional<Fault> free_space_problem(const std::filesystem::path& dir, double min_free_gb);

class StoreRecorder final : public sequencer::JobRecorder {
 public:
  // Fields the journal already holds complete go to the reconstruction at once (resume).
  StoreRecorder(Job& job, const Clock& clock, RecorderOptions options);
  StoreRecorder(Job& job, const Clock& clock, CameraIntrinsics intrinsics);

  std::set<int> completed_fields() override { return job_.completed_fields(); }
  void event(const sequencer::JobEvent& event) override;
  // The field's files are written and synced on the recorder's storage thread when
  // it has a loop (options.io), the journal record and `done` follow on the loop.
  void persist(const sequencer::FieldResult& field, drivers::Completion<> done) override;
  void finish(drivers::Completion<> done) override;
  std::optional<Fault> storage_problem() override { return free_space_problem(job_.dir(), options_.min_free_gb); }

  // After finish: the number of defects reported (for the PLC's status block).
  std::optional<int> defects_reported() const { return defects_reported_; }

 private:
  Job& job_;
  const Clock& clock_;
  RecorderOptions options_;
  std::chrono::steady_clock::time_point started_ = std::chrono::steady_clock::now();
  std::optional<int> defects_reported_;
  // Expires with the recorder: a write still in flight then records nothing.
  std::shared_ptr<char> alive_ = std::make_shared<char>();
  // Last, so that it is joined first: an in-flight write finishes before the rest goes.
  std::unique_ptr<boost::asio::thread_pool> storage_;
};

}  // namespace thermocell::controller
