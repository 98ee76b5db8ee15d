#pragma once

#include <boost/asio/io_context.hpp>

#include <Eigen/Core>
#include <atomic>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "config/asio_clock.hpp"
#include "config/plan.hpp"
#include "drivers/camera.hpp"
#include "drivers/lamps.hpp"
#include "drivers/projector.hpp"
#include "drivers/robot.hpp"
#include "reconstruction/camera.hpp"
#include "reconstruction/lockin.hpp"
#include "reconstruction/spots.hpp"

// One field, end to end (ARCHITECTURE.md "One field, end to end", steps 1-3), on
// the event loop, through the device interfaces only:
//   Move            the flange to the field (base_from_cam * cam_from_flange), in position
//   ReferencePoints a background frame, then per reference point: project, average
//                   frames, blank, find the spot near where the robot pose predicts it
//   LockIn          per frequency: lamps on (their phase reference t0), stream into the
//                   demodulator until the window is complete, stream off, lamps off
//                   (read back), the robot must have stood still throughout
// Any failure ends the field with the device's error after the field's own
// cleanup (stream stopped, lamps off, projector blank); the sequencer then aborts.
namespace thermocell::sequencer {

enum class FieldPhase { Idle, Move, ReferencePoints, LockIn, Done };
std::string_view to_string(FieldPhase phase);

struct SpotObservation {
  int index = 0;  // into the field's reference points
  Eigen::Vector3d point_in_part = Eigen::Vector3d::Zero();
  Eigen::Vector2d predicted_px = Eigen::Vector2d::Zero();  // from the robot pose
  SpotDetection detection;
};

struct LockInOutcome {
  config::LockInStep step;
  Clock::time_point phase_reference;
  LockInResult result;
  drivers::StreamStats stream;
  drivers::StandstillReport standstill;
};

struct FieldResult {
  int field_id = 0;
  drivers::MoveDone move;
  Rigid3d base_from_cam_robot;  // the camera pose from the robot's actual pose and the calibration
  std::vector<SpotObservation> spots;
  std::vector<LockInOutcome> lockin;
  Clock::time_point started, finished;
};

struct FieldRunnerSettings {
  CameraIntrinsics intrinsics;  // calibrated
  Rigid3d flange_from_cam;      // calibrated
  double spot_search_radius_px = 40;
  // Slack on every phase's own time (a lock-in's deadline is its periods plus this).
  Clock::duration margin = std::chrono::seconds(30);
  // Each step of making the cell safe (stream off, lamps off, projector blank,
  // robot stop): a device that does not confirm within it is reported and the
  // next one is made safe, so Aborting ends in bounded time whatever answers.
  Clock::duration safe_margin = std::chrono::seconds(5);
};

class FieldRunner {
 public:
  struct Devices {
    drivers::Robot& robot;
    drivers::Lamps& lamps;
    drivers::Projector& projector;
    drivers::Camera& camera;
  };
  FieldRunner(boost::asio::io_context& io, Devices devices, FieldRunnerSettings settings, const Clock& clock);
  ~FieldRunner();

  // Runs one field of `plan`; `done` gets the result or the first error. One field at a time.
  void run(const config::PlanConfig& plan, const config::FieldPlan& field, drivers::Completion<FieldResult> done);
  FieldPhase phase() const { return phase_; }
  bool running() const { return run_ != nullptr; }
  // Abandons the running field at once (Abort): its cleanup runs, then its
  // completion gets Cancelled with `why`.
  void abort(const std::string& why);
  // Whether the last field failed because its measurement was void (a frame lost,
  // a lock-in record not valid) while every device worked: measuring it again may
  // succeed, where any other failure is a fault of the cell.
  bool last_failure_voided() const { return last_failure_voided_; }

 private:
  struct Run;
  void move();
  void reference_points();
  void next_point();
  void lockin_step();
  void finish_lockin();
  void fail(drivers::DeviceError error, bool voided = false);
  void succeed();

  boost::asio::io_context& io_;
  Devices devices_;
  FieldRunnerSettings settings_;
  const Clock& clock_;
  FieldPhase phase_ = FieldPhase::Idle;
  std::shared_ptr<Run> run_;
  bool last_failure_voided_ = false;
};

}  // namespace thermocell::sequencer
