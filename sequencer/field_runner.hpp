#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/thread_pool.hpp>

#include <Eigen/Core>
#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <variant>
#include <vector>

#include <opencv2/core.hpp>

#include "config/plan.hpp"
#include "core/asio_clock.hpp"
#include "sequencer/job_event.hpp"
#include "drivers/camera.hpp"
#include "drivers/lamps.hpp"
#include "drivers/projector.hpp"
#include "drivers/robot.hpp"
#include "reconstruction/camera/camera.hpp"
#include "reconstruction/lockin/lockin.hpp"
#include "reconstruction/spots/spots.hpp"

// One field, end to end (ARCHITECTURE.md "One field, end to end", steps 1-4), as a
// transition table on the event loop, through the device interfaces only:
//
//   Move              the flange to the field (base_from_cam * cam_from_flange), in position
//   BackgroundBlank   projector dark ...
//   BackgroundGrab    ... and a background frame averaged, that spots are found against
//   PointProject      per reference point: project it,
//   PointGrab         average frames, find the spot near where the robot pose predicts it,
//   PointBlank        blank
//   StreamOn          per lock-in frequency: the stream first (a camera takes a while to
//                     send its first frame, which must not eat into the transient periods),
//   LampsOn           the lamps (their phase reference t0 starts the demodulator),
//   Record            frames into the demodulator until its window is complete,
//   LampsOff          lamps off, read back,
//   StreamOff         the stream off,
//   StillnessCheck    the robot stood still and the record is valid
//   Persist           the recorder writes the field; it counts as done once journaled
//
// Each state's entry action starts one device operation; its completion comes back
// as one FieldEvent, processed to completion before the next (events raised while
// one is processed queue behind it). Any failure, or an abort, in any state goes to
// the field's cleanup: CleanupLamps first (5 kW of halogen), then CleanupStream (if
// streaming), then CleanupProjector, and the field ends with the fault. A failure
// whose measurement is void but whose devices all worked carries
// FaultStatus::MeasurementVoid: the sequencer measures the field again.
namespace thermocell::sequencer {

// Coarse phase of a field, for the operator and the PLC.
enum class FieldPhase { Idle, Move, ReferencePoints, LockIn, Persist, Cleanup };
std::string_view to_string(FieldPhase phase);

enum class FieldState {
  Idle,
  Move,
  BackgroundBlank,
  BackgroundGrab,
  PointProject,
  PointGrab,
  PointBlank,
  StreamOn,
  LampsOn,
  Record,
  LampsOff,
  StreamOff,
  StillnessCheck,
  Persist,
  CleanupLamps,
  CleanupStream,
  CleanupProjector,
};
std::string_view to_string(FieldState state);
FieldPhase phase_of(FieldState state);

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

// Where the job's results go: implemented by the controller over its job store.
class JobRecorder {
 public:
  virtual ~JobRecorder() = default;
  // Fields the job's journal already holds as complete (resume).
  virtual std::set<int> completed_fields() = 0;
  virtual void event(const JobEvent& event) = 0;
  // Writes the field's results; the field counts as done once `done` is called with success.
  virtual void persist(const FieldResult& field, drivers::Completion<> done) = 0;
  // After the last field: model and report.
  virtual void finish(drivers::Completion<> done) = 0;
  // Checked before each field: a reason the job must not measure now (too little
  // free space for the field's files). The job then holds with it as its reason.
  virtual std::optional<Fault> storage_problem() { return std::nullopt; }
};

struct FieldRunnerSettings {
  CameraIntrinsics intrinsics;  // calibrated
  Rigid3d flange_from_cam;      // calibrated
  double spot_search_radius_px = 40;
  // Slack on every state's own time (a lock-in's deadline is its periods plus this).
  Clock::duration margin = std::chrono::seconds(30);
  // Each step of making the cell safe (lamps off, stream off, projector blank,
  // robot stop): a device that does not confirm within it is reported and the
  // next one is made safe, so Aborting ends in bounded time whatever answers.
  Clock::duration safe_margin = std::chrono::seconds(5);
  // How often the loop looks at the frame sink and the state's deadline.
  std::chrono::milliseconds tick{5};
  // A lock-in run whose phase reference is less certain than this is void. The
  // demo's clean dry runs spread 2-80 mrad between fields with no false defect;
  // under load, spreads of 260-320 mrad gave hundreds (tools/bench soak).
  double max_phase_reference_error_rad = 0.15;
  // The lock-in images of a run are finished on a thread of the runner's, the
  // verdict taken back on the loop. Off for a test that never runs the loop.
  bool demodulate_off_loop = true;

  // Throws ConfigError-free std::invalid_argument naming the member: these are
  // built in code (from the cell file), so a bad value is a programming error.
  void check() const;
};

// The one event type of the table: a device operation's completion (Done with its
// value, or Failed with its fault), a Tick of the loop's timer, or an Abort.
struct FieldEvent {
  enum class Kind { Done, Failed, Tick, Abort };
  using Value = std::variant<std::monostate, drivers::MoveDone, drivers::AveragedFrame, drivers::ExcitationStarted,
                             drivers::LampReadback, drivers::StreamStats>;
  Kind kind = Kind::Tick;
  std::uint64_t operation = 0;  // which device operation completed; 0 for Tick and Abort
  Value value;
  std::optional<Fault> fault;  // Failed, Abort
};

class FieldRunner {
 public:
  struct Devices {
    drivers::Robot& robot;
    drivers::Lamps& lamps;
    drivers::Projector& projector;
    drivers::Camera& camera;
  };
  // `io` drives the Tick timer only; a test that never runs it fires tick() itself.
  FieldRunner(boost::asio::io_context& io, Devices devices, FieldRunnerSettings settings, const Clock& clock);
  ~FieldRunner();
  FieldRunner(const FieldRunner&) = delete;
  FieldRunner& operator=(const FieldRunner&) = delete;

  // Runs one field of `plan` and has `recorder` persist it; `done` gets the result
  // once persisted, or the first fault after the cleanup. One field at a time.
  void run(const config::PlanConfig& plan, const config::FieldPlan& field, JobRecorder& recorder,
           drivers::Completion<FieldResult> done);
  // Abandons the running field at once: its cleanup runs, then its completion gets `why`.
  void abort(const Fault& why);
  // What the timer does every settings.tick: the Record state's look at the sink,
  // and every state's deadline.
  void tick();

  FieldState state() const { return state_; }
  FieldPhase phase() const { return phase_of(state_); }
  bool running() const { return state_ != FieldState::Idle; }

 private:
  struct Run;
  class DemodulatorSink;
  using Kind = FieldEvent::Kind;
  // A row of the table, read like the diagram: in state `from`, event `on`, when
  // `guard` holds (nullptr: always), run `effect` (nullptr: none) and enter `to`.
  // Rows are tried in order; the first whose guard holds is taken.
  using Guard = bool (FieldRunner::*)(const FieldEvent&) const;
  using Effect = void (FieldRunner::*)(const FieldEvent&);
  struct Row {
    FieldState from;
    Kind on;
    Guard guard;
    const char* guard_name;  // for the diagram
    Effect effect;
    FieldState to;
  };
  static const Row kTable[];

 public:
  // The table as a Mermaid state diagram: one line a row, then the failure rule
  // that no row names; docs/ARCHITECTURE.md shows the same.
  static std::string table_diagram();

 private:
  void dispatch(FieldEvent event);
  void drain();
  void process(const FieldEvent& event);
  void enter(FieldState next);
  template <class T>
  drivers::Completion<T> reply();
  // The member of the cell's projectors that draws the current reference point; on
  // none, the step has failed and nullptr is returned.
  drivers::Projector* point_projector();
  void start_ticking();

  // Entry actions.
  void move();
  void lamps_on();
  void stillness_check();
  void conclude_lockin(LockInResult result, drivers::Completion<drivers::Done> done);
  void finish();

  // Guards.
  bool has_points(const FieldEvent& e) const;
  bool no_points(const FieldEvent& e) const { return !has_points(e); }
  bool more_points(const FieldEvent& e) const;
  bool last_point_lockin(const FieldEvent& e) const;
  bool phase_reference_uncertain(const FieldEvent& e) const;
  bool frame_lost(const FieldEvent& e) const;
  bool window_full(const FieldEvent& e) const;
  bool more_frequencies(const FieldEvent& e) const;
  bool streaming(const FieldEvent&) const { return streaming_; }

  // Effects.
  void take_move(const FieldEvent& e);
  void take_background(const FieldEvent& e);
  void find_spot(const FieldEvent& e);
  void next_point(const FieldEvent& e);
  void void_phase_reference(const FieldEvent& e);
  void start_demodulator(const FieldEvent& e);
  void void_lost_frame(const FieldEvent& e);
  void take_stream(const FieldEvent& e);
  void next_frequency(const FieldEvent& e);
  void stop_sink(const FieldEvent& e);
  // A failure, an abort or a deadline: the fault kept, the cleanup next.
  void fail(Fault fault);
  std::string deadline_problem() const;

  Clock::time_point soon() const { return clock_.now() + settings_.margin; }
  Clock::time_point safe_soon() const { return clock_.now() + settings_.safe_margin; }

  Devices devices_;
  FieldRunnerSettings settings_;
  const Clock& clock_;
  boost::asio::steady_timer timer_;
  FieldState state_ = FieldState::Idle;
  std::unique_ptr<Run> run_;
  // Owned here, not by the run: frames may reach it until the camera confirms the
  // stream off, even after the run's cleanup gave up waiting.
  std::unique_ptr<DemodulatorSink> sink_;
  bool streaming_ = false;
  std::uint64_t operation_ = 0;  // the device operation the current state waits for
  std::deque<FieldEvent> queue_;
  bool dispatching_ = false;
  // Last, so that it is joined first: a finish still running owns what it uses.
  std::unique_ptr<boost::asio::thread_pool> finisher_;
};

}  // namespace thermocell::sequencer
