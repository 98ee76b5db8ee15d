#include "sequencer/field_runner.hpp"

#include <boost/asio/steady_timer.hpp>

#include <fmt/format.h>
#include <opencv2/core.hpp>

#include "config/logging.hpp"

namespace thermocell::sequencer {

using drivers::DeviceError;
using drivers::DeviceStatus;
using drivers::Result;

std::string_view to_string(FieldPhase phase) {
  switch (phase) {
    case FieldPhase::Idle: return "Idle";
    case FieldPhase::Move: return "Move";
    case FieldPhase::ReferencePoints: return "ReferencePoints";
    case FieldPhase::LockIn: return "LockIn";
    case FieldPhase::Done: return "Done";
  }
  return "unknown";
}

namespace {

Clock::duration seconds(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

// A view of the averaged frame's pixels, no copy: valid while the frame lives.
cv::Mat view_of(const drivers::AveragedFrame& f) {
  return cv::Mat(f.height, f.width, CV_32FC1, const_cast<float*>(f.pixels.data()));
}

// Frames from the camera's thread straight into the demodulator; the loop only
// reads the flags. The stream starts before the lamps, so the demodulator (which
// needs the lamps' phase reference) is attached once they are on; frames before
// that are not part of the run and are dropped. The demodulator is read (finish)
// after the stream has stopped.
class DemodulatorSink final : public drivers::FrameSink {
 public:
  void attach(LockInDemodulator& demodulator) { demodulator_.store(&demodulator, std::memory_order_release); }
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

}  // namespace

struct FieldRunner::Run {
  config::PlanConfig plan;
  config::FieldPlan field;
  drivers::Completion<FieldResult> done;
  FieldResult result;
  std::size_t point = 0;
  std::size_t step = 0;
  cv::Mat background;
  std::unique_ptr<LockInDemodulator> demodulator;
  std::unique_ptr<DemodulatorSink> sink;
  Clock::time_point step_deadline;
  bool streaming = false;
  std::unique_ptr<boost::asio::steady_timer> poll;
};

FieldRunner::FieldRunner(boost::asio::io_context& io, Devices devices, FieldRunnerSettings settings, const Clock& clock)
    : io_(io), devices_(devices), settings_(std::move(settings)), clock_(clock) {}

FieldRunner::~FieldRunner() = default;

void FieldRunner::run(const config::PlanConfig& plan, const config::FieldPlan& field, drivers::Completion<FieldResult> done) {
  if (run_) {
    done(DeviceError{"sequencer", DeviceStatus::InvalidState, "a field is already running"});
    return;
  }
  run_ = std::make_shared<Run>();
  run_->plan = plan;
  run_->field = field;
  run_->done = std::move(done);
  run_->result.field_id = field.id;
  run_->result.started = clock_.now();
  run_->poll = std::make_unique<boost::asio::steady_timer>(io_);
  move();
}

void FieldRunner::move() {
  phase_ = FieldPhase::Move;
  drivers::MoveCommand command;
  command.field_id = run_->field.id;
  command.base_from_tool_target = run_->field.base_from_cam * settings_.flange_from_cam.inverse();
  command.base_number = run_->plan.robot.base_number;
  command.tool_number = run_->plan.robot.tool_number;
  command.motion = run_->plan.robot.motion;
  command.speed_pct = run_->plan.robot.speed_pct;
  logging::get("sequencer")->info("field {}: moving", run_->field.id);
  // The robot driver adds its own deadline from distance and speed; this is the outer bound.
  devices_.robot.move(command, clock_.now() + settings_.margin * 10, [this, run = run_](Result<drivers::MoveDone> r) {
    if (run != run_) return;
    if (!r.ok()) {
      fail(r.error());
      return;
    }
    run->result.move = r.value();
    run->result.base_from_cam_robot = r.value().base_from_tool_actual * settings_.flange_from_cam;
    if (run->plan.pose_method == config::PoseMethod::Robot || run->field.reference_points_in_part.empty()) {
      lockin_step();
    } else {
      reference_points();
    }
  });
}

void FieldRunner::reference_points() {
  phase_ = FieldPhase::ReferencePoints;
  // The background first, with the projector dark: spots are found against it.
  devices_.projector.blank(clock_.now() + settings_.margin, [this, run = run_](Result<> blanked) {
    if (run != run_) return;
    if (!blanked.ok()) {
      fail(blanked.error());
      return;
    }
    devices_.camera.grab_average(run->plan.frames_per_reference_point, clock_.now() + settings_.margin,
                                 [this, run](Result<drivers::AveragedFrame> f) {
                                   if (run != run_) return;
                                   if (!f.ok()) {
                                     fail(f.error());
                                     return;
                                   }
                                   run->background = view_of(f.value()).clone();  // kept for every point of the field
                                   run->point = 0;
                                   next_point();
                                 });
  });
}

void FieldRunner::next_point() {
  if (run_->point == run_->field.reference_points_in_part.size()) {
    lockin_step();
    return;
  }
  const Eigen::Vector3d p = run_->field.reference_points_in_part[run_->point];
  devices_.projector.project_point(p, clock_.now() + settings_.margin, [this, run = run_, p](Result<> lit) {
    if (run != run_) return;
    if (!lit.ok()) {
      fail(lit.error());
      return;
    }
    devices_.camera.grab_average(run->plan.frames_per_reference_point, clock_.now() + settings_.margin,
                                 [this, run, p](Result<drivers::AveragedFrame> f) {
                                   if (run != run_) return;
                                   if (!f.ok()) {
                                     fail(f.error());
                                     return;
                                   }
                                   SpotObservation o;
                                   o.index = static_cast<int>(run->point);
                                   o.point_in_part = p;
                                   const Eigen::Vector3d in_cam = run->result.base_from_cam_robot.inverse() * p;
                                   o.predicted_px = project(settings_.intrinsics, in_cam);
                                   SpotOptions options;
                                   options.predicted_px = o.predicted_px;
                                   options.search_radius_px = settings_.spot_search_radius_px;
                                   o.detection = detect_spot(view_of(f.value()), run->background, options);
                                   run->result.spots.push_back(std::move(o));
                                   devices_.projector.blank(clock_.now() + settings_.margin, [this, run](Result<> dark) {
                                     if (run != run_) return;
                                     if (!dark.ok()) {
                                       fail(dark.error());
                                       return;
                                     }
                                     ++run->point;
                                     next_point();
                                   });
                                 });
  });
}

void FieldRunner::lockin_step() {
  phase_ = FieldPhase::LockIn;
  if (run_->step == run_->plan.lockin.size()) {
    succeed();
    return;
  }
  const config::LockInStep step = run_->plan.lockin[run_->step];
  const double periods = step.transient_periods + step.measurement_periods;
  drivers::ExcitationCommand command;
  command.frequency_hz = step.frequency_hz;
  command.amplitude_pct = run_->plan.excitation.amplitude_pct;
  command.offset_pct = run_->plan.excitation.offset_pct;
  command.max_on_time = seconds(periods / step.frequency_hz) + settings_.margin;
  logging::get("sequencer")->info("field {}: lock-in at {} Hz, {} + {} periods", run_->field.id, step.frequency_hz,
                                  step.transient_periods, step.measurement_periods);
  devices_.robot.mark_standstill_reference();
  // The stream first, then the lamps: a camera takes a while (the simulated one up
  // to 100 ms of real time) to send its first frame, which must not eat into the
  // transient periods the window starts after.
  run_->sink = std::make_unique<DemodulatorSink>();
  // Counted as streaming from the request on: frames may reach the sink before the
  // completion does, so an abort in between must still stop the stream before the
  // sink goes away.
  run_->streaming = true;
  devices_.camera.start_stream({step.frame_rate_hz}, *run_->sink, clock_.now() + settings_.margin,
                               [this, run = run_, step, periods, command](Result<> started) {
    if (run != run_) return;
    if (!started.ok()) {
      fail(started.error());
      return;
    }
    devices_.lamps.start(command, clock_.now() + settings_.margin, [this, run, step, periods](Result<drivers::ExcitationStarted> s) {
      if (run != run_) return;
      if (!s.ok()) {
        fail(s.error());
        return;
      }
      LockInOutcome outcome;
      outcome.step = step;
      outcome.phase_reference = s.value().phase_reference;
      run->result.lockin.push_back(outcome);
      LockInSettings settings;
      settings.width = settings_.intrinsics.width_px;
      settings.height = settings_.intrinsics.height_px;
      settings.frequency_hz = step.frequency_hz;
      settings.phase_reference_s = to_seconds(outcome.phase_reference);
      settings.transient_periods = step.transient_periods;
      settings.measurement_periods = step.measurement_periods;
      run->demodulator = std::make_unique<LockInDemodulator>(settings);
      run->sink->attach(*run->demodulator);
      run->step_deadline = outcome.phase_reference + seconds(periods / step.frequency_hz) + settings_.margin;
      // Poll the sink's flags on the loop: the camera thread never calls into the loop.
      auto poll = std::make_shared<std::function<void()>>();
      *poll = [this, run, poll] {
        if (run != run_) return;
        // Ending the poll destroys this lambda: keep what is needed on the stack.
        FieldRunner* const self = this;
        const std::shared_ptr<std::function<void()>> keep = poll;
        if (run->sink->lost()) {
          const double f = run->plan.lockin[run->step].frequency_hz;
          *keep = nullptr;
          self->fail(DeviceError{"camera", DeviceStatus::DeviceFault,
                                 "a frame was lost during the lock-in run at " + std::to_string(f) + " Hz: the field is void"},
                     true);
          return;
        }
        if (run->sink->complete()) {
          *keep = nullptr;
          self->finish_lockin();
          return;
        }
        if (clock_.now() > run->step_deadline) {
          *keep = nullptr;
          self->fail(DeviceError{"camera", DeviceStatus::Timeout, "the lock-in window did not fill before its deadline"});
          return;
        }
        run->poll->expires_after(std::chrono::milliseconds(5));
        run->poll->async_wait([poll](const boost::system::error_code& ec) {
          if (!ec && *poll) (*poll)();
        });
      };
      (*poll)();
    });
  });
}

void FieldRunner::finish_lockin() {
  devices_.camera.stop_stream(clock_.now() + settings_.margin, [this, run = run_](Result<drivers::StreamStats> stopped) {
    if (run != run_) return;
    run->streaming = false;
    if (!stopped.ok()) {
      fail(stopped.error());
      return;
    }
    devices_.lamps.off(clock_.now() + settings_.margin, [this, run, stats = stopped.value()](Result<drivers::LampReadback> off) {
      if (run != run_) return;
      if (!off.ok()) {
        fail(off.error());
        return;
      }
      LockInOutcome& outcome = run->result.lockin.back();
      outcome.stream = stats;
      outcome.result = run->demodulator->finish();
      outcome.standstill = devices_.robot.standstill_report();
      if (!outcome.standstill.still) {
        fail(DeviceError{"robot", DeviceStatus::DeviceFault,
                         "the robot moved during the lock-in run (" + std::to_string(outcome.standstill.max_translation_mm) +
                             " mm): the field is void"});
        return;
      }
      if (!outcome.result.valid) {
        const LockInStats& st = outcome.result.stats;
        fail(DeviceError{"camera", DeviceStatus::DeviceFault,
                         fmt::format("lock-in record at {} Hz not valid: {} ({} frames used, {} discarded, interval {:.4f} s "
                                     "mean, {:.4f} s max, jitter {:.4f} s rms, {} id gaps)",
                                     outcome.step.frequency_hz, outcome.result.invalid_reason, st.frames_used,
                                     st.frames_discarded, st.mean_interval_s, st.max_interval_s, st.interval_jitter_rms_s,
                                     st.gaps)},
             true);
        return;
      }
      ++run->step;
      lockin_step();
    });
  });
}

void FieldRunner::abort(const std::string& why) {
  if (run_) fail(DeviceError{"sequencer", DeviceStatus::Cancelled, why});
}

void FieldRunner::succeed() {
  phase_ = FieldPhase::Done;
  auto run = std::move(run_);
  run->result.finished = clock_.now();
  logging::get("sequencer")->info("field {}: measured", run->field.id);
  run->done(std::move(run->result));
}

void FieldRunner::fail(DeviceError error, bool voided) {
  // The field's own cleanup, whatever happens to it: stream off, lamps off,
  // projector dark. The sequencer's abort then makes every device safe again.
  last_failure_voided_ = voided;
  auto run = std::move(run_);
  phase_ = FieldPhase::Done;
  logging::get("sequencer")->error("field {}: {}; cleaning up (stream off, lamps off, projector blank)", run->field.id,
                                   error.to_string());
  const auto deadline = clock_.now() + settings_.safe_margin;
  auto after_stream = [this, run, error, deadline](auto) {
    devices_.lamps.off(deadline, [this, run, error, deadline](Result<drivers::LampReadback>) {
      devices_.projector.blank(deadline, [run, error](Result<>) { run->done(error); });
    });
  };
  if (run->streaming) {
    devices_.camera.stop_stream(deadline, after_stream);
  } else {
    after_stream(0);
  }
}

}  // namespace thermocell::sequencer
