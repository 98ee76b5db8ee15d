#pragma once

#include "config/clock.hpp"
#include "controller/job_store.hpp"
#include "reconstruction/camera.hpp"
#include "sequencer/sequencer.hpp"

// The sequencer's JobRecorder over a job folder: a measured field becomes
// fields/<n>/ (amplitude_<f>.tiff, phase_<f>.tiff, pose.json as the texturing reads
// them, spots.json), every file synced, and only then its "field_complete" journal
// record. The pose written is the robot's (kinematic chain); the PnP pose from the
// spots is the reconstruction's, which is not built yet.
namespace thermocell::controller {

class StoreRecorder final : public sequencer::JobRecorder {
 public:
  StoreRecorder(Job& job, const Clock& clock, CameraIntrinsics intrinsics);

  std::set<int> completed_fields() override { return job_.completed_fields(); }
  void event(const std::string& name, const std::string& detail) override;
  // On the event loop: the writes of one field (two TIFFs per frequency) take tens of ms.
  void persist(const sequencer::FieldResult& field, drivers::Completion<> done) override;
  void finish(drivers::Completion<> done) override;

 private:
  Job& job_;
  const Clock& clock_;
  CameraIntrinsics intrinsics_;
};

}  // namespace thermocell::controller
