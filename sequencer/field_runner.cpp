#include "sequencer/field_runner.hpp"

#include <boost/asio/post.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <atomic>
#include <numbers>
#include <stdexcept>

#include "core/enum_names.hpp"
#include "core/logging.hpp"

namespace thermocell::sequencer {

using drivers::Result;
using S = FieldState;

constexpr std::string_view kFieldPhaseNames[] = {"Idle", "Move", "ReferencePoints", "LockIn", "Persist", "Cleanup"};

std::string_view to_string(FieldPhase phase) {
  return name_at(kFieldPhaseNames, phase);
}

constexpr std::string_view kFieldStateNames[] = {
    "Idle",           "Move",     "BackgroundBlank", "BackgroundGrab", "PointProject",    "PointGrab",
    "PointBlank",     "StreamOn", "LampsOn",         "Record",         "LampsOff",        "StreamOff",
    "StillnessCheck", "Persist",  "CleanupLamps",    "CleanupStream",  "CleanupProjector"};

std::string_view to_string(FieldState state) {
  return name_at(kFieldStateNames, state);
}

FieldPhase phase_of(FieldState state) {
  switch (state) {
    case S::Idle: return FieldPhase::Idle;
    case S::Move: return FieldPhase::Move;
    case S::BackgroundBlank:
    case S::BackgroundGrab:
    case S::PointProject:
    case S::PointGrab:
    case S::PointBlank: return FieldPhase::ReferencePoints;
    case S::StreamOn:
    case S::LampsOn:
    case S::Record:
    case S::LampsOff:
    case S::StreamOff:
    case S::StillnessCheck: return FieldPhase::LockIn;
    case S::Persist: return FieldPhase::Persist;
    case S::CleanupLamps:
    case S::CleanupStream:
    case S::CleanupProjector: return FieldPhase::Cleanup;
  }
  return FieldPhase::Idle;
}

void FieldRunnerSettings::check() const {
  const auto require = [](bool ok, const char* what) {
    if (!ok) throw std::invalid_argument(std::string("FieldRunnerSettings: ") + what);
  };
  require(intrinsics.width_px > 0 && intrinsics.height_px > 0, "intrinsics without an image size");
  require(spot_search_radius_px > 0, "spot_search_radius_px must be above 0");
  require(margin > Clock::duration::zero(), "margin must be above 0");
  require(safe_margin > Clock::duration::zero(), "safe_margin must be above 0");
  require(tick > std::chrono::milliseconds::zero(), "tick must be above 0");
  require(max_phase_reference_error_rad > 0, "max_phase_reference_error_rad must be above 0");
}

namespace {

Clock::duration seconds(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

// A view of the averaged frame's pixels, no copy: valid while the frame lives.
cv::Mat view_of(const drivers::AveragedFrame& f) {
  return cv::Mat(f.height, f.width, CV_32FC1, const_cast<float*>(f.pixels.data()));
}

// The device a state waits for, named when the state outlives its deadline.
FaultSource source_of(FieldState state) {
  switch (state) {
    case S::Move: return FaultSource::Robot;
    case S::BackgroundBlank:
    case S::PointProject:
    case S::PointBlank:
    case S::CleanupProjector: return FaultSource::Projector;
    case S::BackgroundGrab:
    case S::PointGrab:
    case S::StreamOn:
    case S::Record:
    case S::StreamOff:
    case S::CleanupStream: return FaultSource::Camera;
    case S::LampsOn:
    case S::LampsOff:
    case S::CleanupLamps: return FaultSource::Lamps;
    case S::Persist: return FaultSource::Storage;
    case S::Idle:
    case S::StillnessCheck: return FaultSource::Sequencer;
  }
  return FaultSource::Sequencer;
}

// Below this median pixel SNR a lock-in record holds no lamp modulation
// (stillness_check).
constexpr double kMinMedianSnr = 5;

// The median of every 16th pixel's SNR: the image's, to a fraction of a percent,
// at a sixteenth of the work on the loop.
double median_snr(const std::vector<float>& snr) {
  std::vector<float> sample;
  for (std::size_t i = 0; i < snr.size(); i += 16) sample.push_back(snr[i]);
  if (sample.empty()) return 0;
  const auto middle = sample.begin() + static_cast<std::ptrdiff_t>(sample.size() / 2);
  std::nth_element(sample.begin(), middle, sample.end());
  return *middle;
}

}  // namespace

// Frames from the camera's thread straight into the demodulator; the loop only
// reads the flags on its Tick. The stream starts before the lamps, so the
// demodulator (which needs the lamps' phase reference) is attached once they are
// on; frames before that are not part of the run and are dropped.
class FieldRunner::DemodulatorSink final : public drivers::FrameSink {
 public:
  // Before each stream: no demodulator, no flags.
  void reset() {
    demodulator_.store(nullptr, std::memory_order_release);
    complete_.store(false);
    lost_.store(false);
  }
  void attach(LockInDemodulator* demodulator) { demodulator_.store(demodulator, std::memory_order_release); }
  void on_frame(const drivers::FrameView& f) override {
    LockInDemodulator* d = demodulator_.load(std::memory_order_acquire);
    if (d == nullptr) return;
    d->add_frame(f.pixels, f.stride_px, f.frame_id, to_seconds(f.host_time));
    if (d->window_complete()) complete_.store(true);
  }
  void on_frame_lost(std::uint64_t expected, std::uint64_t got) override {
    if (LockInDemodulator* d = demodulator_.load(std::memory_order_acquire)) d->frame_lost(expected, got);
    lost_.store(true);
  }
  bool complete() const { return complete_.load(); }
  bool lost() const { return lost_.load(); }

 private:
  std::atomic<LockInDemodulator*> demodulator_{nullptr};
  std::atomic<bool> complete_{false};
  std::atomic<bool> lost_{false};
};

struct FieldRunner::Run {
  config::PlanConfig plan;
  config::FieldPlan field;
  JobRecorder* recorder = nullptr;
  drivers::Completion<FieldResult> done;
  FieldResult result;
  std::optional<Fault> failure;    // set on the way into the cleanup
  FieldState failed_in = FieldState::Idle;  // the state the failure ended
  Clock::time_point deadline;      // of the current state
  std::size_t point = 0;           // reference point being measured
  std::size_t step = 0;            // lock-in frequency being measured
  cv::Mat background;
  std::unique_ptr<LockInDemodulator> demodulator;
  drivers::StreamStats stream;
};

// The table, read like the list in the header. A Failed or Abort event that no row
// names, and a state that outlives its deadline, lead from any measuring state to
// the cleanup (fail); the cleanup goes on whatever each of its steps answers.
const FieldRunner::Row FieldRunner::kTable[] = {
    {S::Move, Kind::Done, &FieldRunner::has_points, "reference points", &FieldRunner::take_move, S::BackgroundBlank},
    {S::Move, Kind::Done, &FieldRunner::no_points, "no reference points", &FieldRunner::take_move, S::StreamOn},
    {S::BackgroundBlank, Kind::Done, nullptr, "", nullptr, S::BackgroundGrab},
    {S::BackgroundGrab, Kind::Done, nullptr, "", &FieldRunner::take_background, S::PointProject},
    {S::PointProject, Kind::Done, nullptr, "", nullptr, S::PointGrab},
    {S::PointGrab, Kind::Done, nullptr, "", &FieldRunner::find_spot, S::PointBlank},
    {S::PointBlank, Kind::Done, &FieldRunner::more_points, "more points", &FieldRunner::next_point, S::PointProject},
    {S::PointBlank, Kind::Done, &FieldRunner::last_point_lockin, "last point, lock-in", nullptr, S::StreamOn},
    {S::PointBlank, Kind::Done, nullptr, "last point, no lock-in", nullptr, S::Persist},
    {S::StreamOn, Kind::Done, nullptr, "", nullptr, S::LampsOn},
    {S::LampsOn, Kind::Done, &FieldRunner::phase_reference_uncertain, "phase reference uncertain",
     &FieldRunner::void_phase_reference, S::CleanupLamps},
    {S::LampsOn, Kind::Done, nullptr, "", &FieldRunner::start_demodulator, S::Record},
    {S::Record, Kind::Tick, &FieldRunner::frame_lost, "frame lost", &FieldRunner::void_lost_frame, S::CleanupLamps},
    {S::Record, Kind::Tick, &FieldRunner::window_full, "window full", nullptr, S::LampsOff},
    {S::LampsOff, Kind::Done, nullptr, "", nullptr, S::StreamOff},
    {S::StreamOff, Kind::Done, nullptr, "", &FieldRunner::take_stream, S::StillnessCheck},
    {S::StillnessCheck, Kind::Done, &FieldRunner::more_frequencies, "more frequencies", &FieldRunner::next_frequency, S::StreamOn},
    {S::StillnessCheck, Kind::Done, nullptr, "last frequency", nullptr, S::Persist},
    {S::Persist, Kind::Done, nullptr, "", nullptr, S::Idle},
    {S::CleanupLamps, Kind::Done, &FieldRunner::streaming, "streaming", nullptr, S::CleanupStream},
    {S::CleanupLamps, Kind::Done, nullptr, "", nullptr, S::CleanupProjector},
    {S::CleanupLamps, Kind::Failed, &FieldRunner::streaming, "streaming", nullptr, S::CleanupStream},
    {S::CleanupLamps, Kind::Failed, nullptr, "", nullptr, S::CleanupProjector},
    {S::CleanupStream, Kind::Done, nullptr, "", &FieldRunner::stop_sink, S::CleanupProjector},
    {S::CleanupStream, Kind::Failed, nullptr, "", &FieldRunner::stop_sink, S::CleanupProjector},
    {S::CleanupProjector, Kind::Done, nullptr, "", nullptr, S::Idle},
    {S::CleanupProjector, Kind::Failed, nullptr, "", nullptr, S::Idle},
};

namespace {

constexpr std::string_view kFieldEventKindNames[] = {"Done", "Failed", "Tick", "Abort"};

std::string_view to_string(FieldEvent::Kind kind) {
  return name_at(kFieldEventKindNames, kind);
}

}  // namespace

std::string FieldRunner::table_diagram() {
  std::string out = "stateDiagram-v2\n    [*] --> Move\n";
  for (const Row& row : kTable) {
    const std::string_view guard = row.guard_name;
    out += fmt::format("    {} --> {} : {}{}\n", to_string(row.from), row.to == S::Idle ? "[*]" : to_string(row.to),
                       to_string(row.on), guard.empty() ? "" : fmt::format(" [{}]", guard));
  }
  out += "    note right of CleanupLamps : on Failed, Abort or a deadline in a measuring state\n";
  return out;
}

FieldRunner::FieldRunner(boost::asio::io_context& io, Devices devices, FieldRunnerSettings settings, const Clock& clock)
    : devices_(devices),
      settings_(std::move(settings)),
      clock_(clock),
      timer_(io),
      sink_(std::make_unique<DemodulatorSink>()) {
  settings_.check();
  if (settings_.demodulate_off_loop) finisher_ = std::make_unique<boost::asio::thread_pool>(1);
}

FieldRunner::~FieldRunner() { sink_->attach(nullptr); }

// ---- the machine ----

void FieldRunner::run(const config::PlanConfig& plan, const config::FieldPlan& field, JobRecorder& recorder,
                      drivers::Completion<FieldResult> done) {
  if (run_) {
    done(Fault{FaultSource::Sequencer, FaultStatus::InvalidState, "a field is already running"});
    return;
  }
  run_ = std::make_unique<Run>();
  run_->plan = plan;
  run_->field = field;
  run_->recorder = &recorder;
  run_->done = std::move(done);
  run_->result.field_id = field.id;
  run_->result.started = clock_.now();
  start_ticking();
  // Like an event: called from a completion (the sequencer starting the next field
  // when one ends), what the entry raises waits for the event being processed.
  const bool outermost = !dispatching_;
  dispatching_ = true;
  enter(S::Move);
  if (outermost) {
    dispatching_ = false;
    drain();
  }
}

void FieldRunner::abort(const Fault& why) {
  if (run_) dispatch(FieldEvent{Kind::Abort, 0, {}, why});
}

void FieldRunner::tick() {
  if (run_) dispatch(FieldEvent{Kind::Tick, 0, {}, std::nullopt});
}

void FieldRunner::start_ticking() {
  timer_.expires_after(settings_.tick);
  timer_.async_wait([this](const boost::system::error_code& ec) {
    if (ec || !run_) return;
    tick();
    if (run_) start_ticking();
  });
}

void FieldRunner::dispatch(FieldEvent event) {
  queue_.push_back(std::move(event));
  drain();
}

void FieldRunner::drain() {
  if (dispatching_) return;  // run to completion: the loop below takes it next
  dispatching_ = true;
  while (!queue_.empty()) {
    const FieldEvent next = std::move(queue_.front());
    queue_.pop_front();
    process(next);
  }
  dispatching_ = false;
}

void FieldRunner::process(const FieldEvent& e) {
  if (!run_) return;
  // A completion of an operation the machine no longer waits for (the state it was
  // started in was left for the cleanup) changes nothing.
  if ((e.kind == Kind::Done || e.kind == Kind::Failed) && e.operation != operation_) return;
  for (const Row& row : kTable) {
    if (row.from != state_ || row.on != e.kind) continue;
    if (row.guard != nullptr && !(this->*row.guard)(e)) continue;
    if (row.effect != nullptr) (this->*row.effect)(e);
    enter(row.to);
    return;
  }
  if (phase_of(state_) == FieldPhase::Cleanup) return;
  // The one place a deadline is checked: every state's, on the Tick.
  if (e.kind == Kind::Tick && clock_.now() > run_->deadline) {
    fail(Fault{source_of(state_), FaultStatus::Timeout, deadline_problem()});
    enter(S::CleanupLamps);
    return;
  }
  if (e.kind == Kind::Failed || e.kind == Kind::Abort) {
    fail(e.fault.value_or(Fault{FaultSource::Sequencer, FaultStatus::Cancelled, "aborted"}));
    enter(S::CleanupLamps);
  }
}

// Starts the state's device operation. The completion of the operation started
// last is the only one the machine listens to.
template <class T>
drivers::Completion<T> FieldRunner::reply() {
  return [this, operation = ++operation_](Result<T> r) {
    if (r.ok()) {
      if constexpr (std::is_same_v<T, drivers::Done>) {
        dispatch(FieldEvent{Kind::Done, operation, {}, std::nullopt});
      } else {
        dispatch(FieldEvent{Kind::Done, operation, r.value(), std::nullopt});
      }
    } else {
      dispatch(FieldEvent{Kind::Failed, operation, {}, r.error()});
    }
  };
}

drivers::Projector* FieldRunner::point_projector() {
  const std::vector<std::string>& names = run_->field.reference_projectors;
  const std::string name = run_->point < names.size() ? names[run_->point] : std::string();
  drivers::Projector* projector = devices_.projector.member(name);
  if (!projector) {
    // The daemon checked the plan against the cell before it started; a plan that
    // still names a projector the cell lacks fails its field, not the process.
    reply<drivers::Done>()(Fault{FaultSource::Projector, FaultStatus::Refused,
                                 "field " + std::to_string(run_->field.id) + ": reference point " +
                                     std::to_string(run_->point) + ": the cell has no projector named '" + name + "'"});
  }
  return projector;
}

void FieldRunner::enter(FieldState next) {
  state_ = next;
  if (next == S::Idle) {
    finish();
    return;
  }
  if (next != S::Record) run_->deadline = soon();
  const Eigen::Vector3d* point =
      run_->point < run_->field.reference_points_in_part.size() ? &run_->field.reference_points_in_part[run_->point] : nullptr;
  const int frames = run_->plan.frames_per_reference_point;
  switch (next) {
    case S::Move: move(); return;
    case S::BackgroundBlank: devices_.projector.blank(soon(), reply<drivers::Done>()); return;
    case S::BackgroundGrab: devices_.camera.grab_average(frames, soon(), reply<drivers::AveragedFrame>()); return;
    case S::PointProject:
      if (drivers::Projector* projector = point_projector()) projector->project_point(*point, soon(), reply<drivers::Done>());
      return;
    case S::PointGrab: devices_.camera.grab_average(frames, soon(), reply<drivers::AveragedFrame>()); return;
    case S::PointBlank:
      if (drivers::Projector* projector = point_projector()) projector->blank(soon(), reply<drivers::Done>());
      return;
    case S::StreamOn:
      devices_.robot.mark_standstill_reference();
      sink_->reset();
      // Counted as streaming from the request on: frames may reach the sink before
      // the completion does, so a failure in between must still stop the stream.
      streaming_ = true;
      devices_.camera.start_stream({run_->plan.lockin[run_->step].frame_rate_hz}, *sink_, soon(), reply<drivers::Done>());
      return;
    case S::LampsOn: lamps_on(); return;
    case S::Record: {
      // The window's own time from t0, plus the slack; Ticks look at the sink.
      const config::LockInStep& step = run_->plan.lockin[run_->step];
      const double periods = step.transient_periods + step.measurement_periods;
      run_->deadline = run_->result.lockin.back().phase_reference + seconds(periods / step.frequency_hz) + settings_.margin;
      return;
    }
    case S::LampsOff: devices_.lamps.off(soon(), reply<drivers::LampReadback>()); return;
    case S::CleanupLamps:
      devices_.lamps.off(safe_soon(), reply<drivers::LampReadback>());
      // Logged once the lamps are commanded off: a log on a full or slow disk must
      // not hold them on.
      logging::get("sequencer")->error("field {} in {}: {}; cleaning up (lamps off, stream off, projector blank)", run_->field.id,
                                       to_string(run_->failed_in), run_->failure->to_string());
      return;
    case S::StreamOff:
    case S::CleanupStream:
      devices_.camera.stop_stream(next == S::StreamOff ? soon() : safe_soon(), reply<drivers::StreamStats>());
      return;
    case S::StillnessCheck: stillness_check(); return;
    case S::Persist: run_->recorder->persist(run_->result, reply<drivers::Done>()); return;
    case S::CleanupProjector: devices_.projector.blank(safe_soon(), reply<drivers::Done>()); return;
    case S::Idle: return;
  }
}

// ---- entry actions ----

void FieldRunner::move() {
  drivers::MoveCommand command;
  command.field_id = run_->field.id;
  command.base_from_tool_target = run_->field.base_from_cam * settings_.flange_from_cam.inverse();
  command.base_number = run_->plan.robot.base_number;
  command.tool_number = run_->plan.robot.tool_number;
  command.motion = run_->plan.robot.motion;
  command.speed_pct = run_->plan.robot.speed_pct;
  logging::get("sequencer")->info("field {}: moving", run_->field.id);
  // The robot driver adds its own deadline from distance and speed; this is the outer bound.
  run_->deadline = clock_.now() + settings_.margin * 10;
  devices_.robot.move(command, run_->deadline, reply<drivers::MoveDone>());
}

void FieldRunner::lamps_on() {
  const config::LockInStep& step = run_->plan.lockin[run_->step];
  const double periods = step.transient_periods + step.measurement_periods;
  drivers::ExcitationCommand command;
  command.frequency_hz = step.frequency_hz;
  command.amplitude_pct = run_->plan.excitation.amplitude_pct;
  command.offset_pct = run_->plan.excitation.offset_pct;
  command.max_on_time = seconds(periods / step.frequency_hz) + settings_.margin;
  logging::get("sequencer")->info("field {}: lock-in at {} Hz, {} + {} periods", run_->field.id, step.frequency_hz,
                                  step.transient_periods, step.measurement_periods);
  devices_.lamps.start(command, soon(), reply<drivers::ExcitationStarted>());
}

void FieldRunner::stillness_check() {
  auto done = reply<drivers::Done>();
  if (!finisher_) {
    conclude_lockin(run_->demodulator->finish(), std::move(done));
    return;
  }
  // The images are computed on the finisher's thread (36 ms at 640x512), not on
  // the loop that answers the PLC, the operator and the lamps' keep-alive. The
  // task owns the demodulator; its result comes back through the loop, where an
  // abort in the meantime (a new operation) leaves it unused.
  boost::asio::post(*finisher_, [this, demodulator = std::move(run_->demodulator), done = std::move(done),
                                 operation = operation_, loop = timer_.get_executor()]() mutable {
    boost::asio::post(loop, [this, result = demodulator->finish(), done = std::move(done), operation]() mutable {
      if (!run_ || operation != operation_ || state_ != S::StillnessCheck) return;
      conclude_lockin(std::move(result), std::move(done));
    });
  });
}

void FieldRunner::conclude_lockin(LockInResult result, drivers::Completion<drivers::Done> done) {
  // Decided here, raised as the state's own completion so that the table says where it leads.
  LockInOutcome& outcome = run_->result.lockin.back();
  outcome.stream = run_->stream;
  outcome.result = std::move(result);
  outcome.standstill = devices_.robot.standstill_report();
  if (!outcome.standstill.still) {
    // The robot answers and stands where it was sent: the measurement, not the
    // device, failed (core/fault.hpp MeasurementVoid). The sequencer measures the
    // field again, and aborts when it keeps creeping.
    done(Fault{FaultSource::Robot, FaultStatus::MeasurementVoid,
               fmt::format("the robot moved during the lock-in run ({:.3f} mm): the field is void",
                           outcome.standstill.max_translation_mm)});
    return;
  }
  if (!outcome.result.valid) {
    const LockInStats& st = outcome.result.stats;
    done(Fault{FaultSource::Camera, FaultStatus::MeasurementVoid,
               fmt::format("lock-in record at {} Hz not valid: {} ({} frames used, {} discarded, interval {:.4f} s "
                           "mean, {:.4f} s max, jitter {:.4f} s rms, {} id gaps)",
                           outcome.step.frequency_hz, outcome.result.invalid_reason, st.frames_used, st.frames_discarded,
                           st.mean_interval_s, st.max_interval_s, st.interval_jitter_rms_s, st.gaps)});
    return;
  }
  // The lamps' sine must be in the record. Where the lamps did not follow the
  // excitation (their watchdog or a breaker switched them off, and the start was
  // acknowledged all the same), every pixel's phase is noise, and stitched into the
  // model it is a field of false defects (one such field at 0.1 Hz, amplitude 0.56
  // counts against 53 around it, gave 82). Noise alone has a median SNR near 1.2; a
  // lit field has hundreds.
  const double snr = median_snr(outcome.result.snr);
  if (!(snr >= kMinMedianSnr)) {
    done(Fault{FaultSource::Lamps, FaultStatus::MeasurementVoid,
               fmt::format("no lamp modulation in the lock-in record at {} Hz: median SNR {:.1f} over the image "
                           "(at least {:.0f}); the lamps did not follow the excitation; the field is void",
                           outcome.step.frequency_hz, snr, kMinMedianSnr)});
    return;
  }
  done(drivers::Done{});
}

// Entering Idle: the run ends. `done` is called last, and may start the next field.
void FieldRunner::finish() {
  timer_.cancel();
  sink_->attach(nullptr);
  std::unique_ptr<Run> run = std::move(run_);
  if (run->failure) {
    run->done(*run->failure);
    return;
  }
  run->result.finished = clock_.now();
  logging::get("sequencer")->info("field {}: measured and stored", run->field.id);
  run->done(std::move(run->result));
}

// ---- guards ----

bool FieldRunner::has_points(const FieldEvent&) const {
  return run_->plan.pose_method != config::PoseMethod::Robot && !run_->field.reference_points_in_part.empty();
}

bool FieldRunner::more_points(const FieldEvent&) const { return run_->point + 1 < run_->field.reference_points_in_part.size(); }

bool FieldRunner::last_point_lockin(const FieldEvent&) const { return !run_->plan.lockin.empty(); }

// A phase reference known only to a fraction of a period shifts the whole field's
// phase; fields stitched with different shifts show seams that the detector takes
// for defects. Such a run is void, never a finding.
bool FieldRunner::phase_reference_uncertain(const FieldEvent& e) const {
  const double f = run_->plan.lockin[run_->step].frequency_hz;
  const auto& started = std::get<drivers::ExcitationStarted>(e.value);
  return 2 * std::numbers::pi * f * to_seconds(started.uncertainty) > settings_.max_phase_reference_error_rad;
}

bool FieldRunner::frame_lost(const FieldEvent&) const { return sink_->lost(); }

bool FieldRunner::window_full(const FieldEvent&) const { return sink_->complete(); }

bool FieldRunner::more_frequencies(const FieldEvent&) const { return run_->step + 1 < run_->plan.lockin.size(); }

// ---- effects ----

void FieldRunner::take_move(const FieldEvent& e) {
  const auto& done = std::get<drivers::MoveDone>(e.value);
  run_->result.move = done;
  run_->result.base_from_cam_robot = done.base_from_tool_actual * settings_.flange_from_cam;
}

void FieldRunner::take_background(const FieldEvent& e) {
  run_->background = view_of(std::get<drivers::AveragedFrame>(e.value)).clone();  // kept for every point of the field
  run_->point = 0;
}

void FieldRunner::find_spot(const FieldEvent& e) {
  SpotObservation o;
  o.index = static_cast<int>(run_->point);
  o.point_in_part = run_->field.reference_points_in_part[run_->point];
  o.predicted_px = project(settings_.intrinsics, run_->result.base_from_cam_robot.inverse() * o.point_in_part);
  SpotOptions options;
  options.predicted_px = o.predicted_px;
  options.search_radius_px = settings_.spot_search_radius_px;
  o.detection = detect_spot(view_of(std::get<drivers::AveragedFrame>(e.value)), run_->background, options);
  run_->result.spots.push_back(std::move(o));
}

void FieldRunner::next_point(const FieldEvent&) { ++run_->point; }

void FieldRunner::void_phase_reference(const FieldEvent& e) {
  const config::LockInStep& step = run_->plan.lockin[run_->step];
  const auto& started = std::get<drivers::ExcitationStarted>(e.value);
  const double phase_error_rad = 2 * std::numbers::pi * step.frequency_hz * to_seconds(started.uncertainty);
  fail(Fault{FaultSource::Lamps, FaultStatus::MeasurementVoid,
             fmt::format("the lamps' start at {} Hz was acknowledged only {:.1f} ms after it was sent: the phase reference is "
                         "uncertain by {:.0f} mrad (limit {:.0f}); the field is void",
                         step.frequency_hz, 1000 * to_seconds(started.uncertainty), 1000 * phase_error_rad,
                         1000 * settings_.max_phase_reference_error_rad)});
}

void FieldRunner::start_demodulator(const FieldEvent& e) {
  const config::LockInStep& step = run_->plan.lockin[run_->step];
  LockInOutcome outcome;
  outcome.step = step;
  outcome.phase_reference = std::get<drivers::ExcitationStarted>(e.value).phase_reference;
  run_->result.lockin.push_back(outcome);
  LockInSettings settings;
  settings.width = settings_.intrinsics.width_px;
  settings.height = settings_.intrinsics.height_px;
  settings.frequency_hz = step.frequency_hz;
  settings.phase_reference_s = to_seconds(outcome.phase_reference);
  settings.transient_periods = step.transient_periods;
  settings.measurement_periods = step.measurement_periods;
  run_->demodulator = std::make_unique<LockInDemodulator>(settings);
  sink_->attach(run_->demodulator.get());
}

void FieldRunner::void_lost_frame(const FieldEvent&) {
  fail(Fault{FaultSource::Camera, FaultStatus::MeasurementVoid,
             fmt::format("a frame was lost during the lock-in run at {} Hz: the field is void",
                         run_->plan.lockin[run_->step].frequency_hz)});
}

void FieldRunner::take_stream(const FieldEvent& e) {
  streaming_ = false;
  sink_->attach(nullptr);
  run_->stream = std::get<drivers::StreamStats>(e.value);
}

void FieldRunner::next_frequency(const FieldEvent&) { ++run_->step; }

void FieldRunner::stop_sink(const FieldEvent&) {
  streaming_ = false;
  sink_->attach(nullptr);
}

void FieldRunner::fail(Fault fault) {
  run_->failure = std::move(fault);
  run_->failed_in = state_;
}

std::string FieldRunner::deadline_problem() const {
  if (state_ == S::Record) {
    return fmt::format("the lock-in window at {} Hz did not fill before its deadline", run_->plan.lockin[run_->step].frequency_hz);
  }
  return fmt::format("field {}: state {} did not end before its deadline", run_->field.id, to_string(state_));
}

}  // namespace thermocell::sequencer
