#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>

#include <functional>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "config/plan.hpp"
#include "drivers/camera.hpp"
#include "drivers/lamps.hpp"
#include "drivers/projector.hpp"
#include "drivers/robot.hpp"
#include "sequencer/field_runner.hpp"
#include "sequencer/packml_machine.hpp"

// The inspection job as a PackML machine (packml_machine.hpp) whose acting states
// do their work through the device interfaces:
//   Resetting   configure and activate every device, check the projector's alignment
//   Starting    open the job (the recorder says which fields are already done)
//   Execute     every field not yet done, one after the other (FieldRunner), each
//               persisted by the recorder before the next starts
//   Holding     the current field finishes, then Held
//   Stopping    the current field finishes, then every device is made safe
//   Aborting    at once: the field is abandoned, every device made safe (lamps off
//               verified, projector blank, robot stopped), whatever failed
//   Completing  the recorder finishes the job (model, report)
// A device fault in any state leads to Aborting with the fault as the stop reason.
// Deadlines: every device action of a state carries one (FieldRunnerSettings::margin
// on top of its own time; a move adds its travel), so Resetting, each field phase,
// Holding and Stopping (which wait for the field) and Aborting end in bounded time;
// Starting, Unholding and Clearing act at once; Completing has its own deadline
// (CompletingDeadline), after which the job aborts, resumable, with every field kept.
namespace thermocell::sequencer {

struct SequencerStatus {
  PackMlState state = PackMlState::Stopped;
  FieldPhase phase = FieldPhase::Idle;
  int current_field = 0;
  std::size_t fields_done = 0;
  std::size_t fields_total = 0;
  std::optional<Fault> stop;  // the fault or command that ended the last run
  std::string stop_reason() const { return stop ? stop->to_string() : std::string(); }
};

// Completing waits for the reconstruction of the last fields, then builds the
// model and the report: computing time, so a bound in real time whatever the
// clock. The seed thesis built its 105-field model in under 2 minutes.
struct CompletingDeadline {
  std::chrono::milliseconds base{std::chrono::minutes(3)};
  std::chrono::milliseconds per_field{std::chrono::seconds(2)};
};

class Sequencer {
 public:
  // A field whose measurement came out void (field_runner.hpp) is measured again
  // this many times before the job aborts.
  static constexpr int kVoidedFieldRetries = 2;

  using Devices = FieldRunner::Devices;
  Sequencer(boost::asio::io_context& io, Devices devices, FieldRunnerSettings settings, const Clock& clock);

  // The job Start will run; refused unless Idle (or Stopped).
  Transition select(const config::PlanConfig& plan, JobRecorder& recorder);
  Transition command(PackMlCommand command);
  SequencerStatus status() const;
  // A fault from outside the four devices (the PLC link, storage): Aborting with it
  // as the stop reason, like a device fault.
  void fault(const Fault& e);
  void set_completing_deadline(CompletingDeadline deadline) { completing_deadline_ = deadline; }
  // Called on every state change (for the PLC status block, logs, the operator).
  void on_change(std::function<void(const SequencerStatus&)> listener) { listener_ = std::move(listener); }

 private:
  void enter(const Transition& t);
  // The acting states' work, one function each (act() picks).
  void act();
  void reset();
  void start_job();
  void stop_safely();
  void abort_safely();
  void complete_job();
  void complete_state();
  void run_next_field();
  void field_finished();
  // `commanded` runs once every device has been told to go safe, before any answer is awaited.
  void make_all_safe(std::function<void(std::vector<Fault>)> done, std::function<void()> commanded = nullptr);
  void journal(const JobEvent& event);
  void bring_up(std::size_t index, std::function<void(std::optional<Fault>)> done);
  std::vector<drivers::Device*> devices() const;
  Clock::time_point soon() const { return clock_.now() + settings_.margin; }
  Clock::time_point safe_soon() const { return clock_.now() + settings_.safe_margin; }  // one make-safe step

  boost::asio::io_context& io_;
  Devices devices_;
  FieldRunnerSettings settings_;
  const Clock& clock_;
  PackMlMachine machine_;
  FieldRunner runner_;
  std::function<void(const SequencerStatus&)> listener_;
  CompletingDeadline completing_deadline_;
  boost::asio::steady_timer completing_timer_;

  std::optional<config::PlanConfig> plan_;
  JobRecorder* recorder_ = nullptr;
  std::vector<int> fields_left_;  // field ids still to measure, in order
  std::size_t next_ = 0;
  bool field_running_ = false;
  int current_field_ = 0;
  std::size_t fields_done_ = 0;
  std::optional<Fault> stop_;
  std::map<int, int> voided_;  // field id -> void measurements so far in this run
  std::uint64_t epoch_ = 0;  // bumped on every state entry: late completions of an old state are ignored
};

}  // namespace thermocell::sequencer
