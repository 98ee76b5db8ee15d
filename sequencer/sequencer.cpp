#include "sequencer/sequencer.hpp"

#include <boost/asio/post.hpp>

#include <memory>

#include "core/logging.hpp"
#include "sequencer/field_order.hpp"

namespace thermocell::sequencer {

using drivers::Result;
using S = PackMlState;

Sequencer::Sequencer(boost::asio::io_context& io, Devices devices, FieldRunnerSettings settings, const Clock& clock)
    : io_(io),
      devices_(devices),
      settings_(std::move(settings)),
      clock_(clock),
      runner_(io, devices, settings_, clock),
      completing_timer_(io) {
  for (drivers::Device* d : this->devices()) {
    d->set_fault_handler([this](const Fault& e) { fault(e); });
  }
}

std::vector<drivers::Device*> Sequencer::devices() const {
  // The lamps first: with 5 kW of halogen, switching them off is the first safe step.
  return {&devices_.lamps, &devices_.projector, &devices_.robot, &devices_.camera};
}

SequencerStatus Sequencer::status() const {
  SequencerStatus s;
  s.state = machine_.state();
  s.phase = runner_.phase();
  s.current_field = current_field_;
  s.fields_done = fields_done_;
  s.fields_total = plan_ ? plan_->fields.size() : 0;
  s.stop = stop_;
  return s;
}

Transition Sequencer::select(const config::PlanConfig& plan, JobRecorder& recorder) {
  const S s = machine_.state();
  if (s != S::Idle && s != S::Stopped && s != S::Complete && s != S::Aborted) {
    return {false, s, s, "a plan is selected only before Start (state " + std::string(to_string(s)) + ")", std::nullopt};
  }
  plan_ = plan;
  recorder_ = &recorder;
  return {true, s, s, "", std::nullopt};
}

Transition Sequencer::command(PackMlCommand command) {
  if (command == PackMlCommand::Start && !plan_) {
    return {false, machine_.state(), machine_.state(), "Start refused: no plan selected", std::nullopt};
  }
  if (command == PackMlCommand::Abort) stop_ = Fault{FaultSource::Operator, FaultStatus::Cancelled, "aborted by command"};
  const Transition t = machine_.command(command);
  if (t.accepted) {
    enter(t);
  } else {
    logging::get("sequencer")->warn("{}", t.reason);
  }
  return t;
}

void Sequencer::enter(const Transition& t) {
  ++epoch_;
  logging::get("sequencer")->info("{} -> {}{}", to_string(t.from), to_string(t.to), t.reason.empty() ? "" : " (" + t.reason + ")");
  if (listener_) listener_(status());
  if (is_acting(machine_.state())) act();
}

void Sequencer::complete_state() {
  const Transition t = machine_.state_complete();
  if (t.accepted) enter(t);
}

void Sequencer::fault(const Fault& e) {
  const Transition t = machine_.fault(e);
  if (!t.accepted) {
    logging::get("sequencer")->warn("while {}: {}", to_string(machine_.state()), e.to_string());
    return;
  }
  stop_ = e;
  enter(t);  // Aborting commands every device safe before anything is written
}

void Sequencer::act() {
  switch (machine_.state()) {
    case S::Resetting: reset(); return;
    case S::Starting: start_job(); return;
    case S::Execute:
      if (!field_running_) run_next_field();
      return;
    case S::Holding:
      if (!field_running_) complete_state();  // otherwise when the field ends
      return;
    case S::Unholding:
    case S::Clearing: complete_state(); return;
    case S::Stopping:
      if (!field_running_) stop_safely();  // otherwise when the field ends
      return;
    case S::Aborting: abort_safely(); return;
    case S::Completing: complete_job(); return;
    default: return;
  }
}

void Sequencer::reset() {
  const std::uint64_t epoch = epoch_;
  stop_.reset();
  bring_up(0, [this, epoch](std::optional<Fault> e) {
    if (epoch != epoch_) return;
    if (e) {
      fault(*e);
      return;
    }
    devices_.projector.check_alignment(soon(), [this, epoch](Result<drivers::AlignmentReport> r) {
      if (epoch != epoch_) return;
      if (!r.ok()) {
        fault(r.error());
      } else if (!r.value().within_limit) {
        const std::string who = r.value().projector.empty() ? "" : "projector '" + r.value().projector + "': ";
        fault(Fault{FaultSource::Projector, FaultStatus::Refused,
                    who + "alignment residual " + std::to_string(r.value().residual_mm) + " mm above the limit"});
      } else {
        complete_state();
      }
    });
  });
}

void Sequencer::start_job() {
  const std::set<int> done = recorder_->completed_fields();
  fields_left_.clear();
  for (const auto& f : plan_->fields) {
    if (done.count(f.id) == 0) fields_left_.push_back(f.id);
  }
  if (!fields_left_.empty()) fields_left_ = measurement_order(*plan_, fields_left_);
  next_ = 0;
  fields_done_ = plan_->fields.size() - fields_left_.size();
  voided_.clear();
  journal({done.empty() ? JobEventKind::Started : JobEventKind::Resumed, {}, {}, std::to_string(fields_left_.size()) + " fields to measure"});
  std::string order;
  for (const int id : fields_left_) order += (order.empty() ? "" : " ") + std::to_string(id);
  journal({JobEventKind::Order, {}, {},
           std::string(to_string(plan_->field_order)) + ": " + order + " (travel " +
               std::to_string(static_cast<int>(travel_mm(*plan_, fields_left_))) + " mm)"});
  complete_state();
}

void Sequencer::stop_safely() {
  const std::uint64_t epoch = epoch_;
  make_all_safe([this, epoch](const std::vector<Fault>&) {
    if (epoch == epoch_) complete_state();
  });
}

void Sequencer::abort_safely() {
  const std::uint64_t epoch = epoch_;
  if (!stop_) stop_ = Fault{FaultSource::Sequencer, FaultStatus::Cancelled, "aborted"};
  runner_.abort(*stop_);
  make_all_safe(
      [this, epoch](const std::vector<Fault>& problems) {
        if (epoch != epoch_) return;
        for (std::size_t i = 0; i < problems.size(); ++i) {
          stop_->detail += (i == 0 ? "; while making safe: " : "; ") + problems[i].to_string();
        }
        journal({JobEventKind::Aborted, {}, stop_, stop_->to_string()});
        complete_state();
      },
      [this] {
        journal({JobEventKind::Aborting, field_running_ ? std::optional<int>(current_field_) : std::nullopt, stop_,
                 stop_->to_string()});
      });
}

void Sequencer::complete_job() {
  const std::uint64_t epoch = epoch_;
  const auto limit = completing_deadline_.base +
                     completing_deadline_.per_field * static_cast<long>(plan_ ? plan_->fields.size() : 0);
  completing_timer_.expires_after(limit);
  completing_timer_.async_wait([this, epoch, limit](const boost::system::error_code& ec) {
    if (ec || epoch != epoch_) return;
    fault(Fault{FaultSource::Reconstruction, FaultStatus::Timeout,
                "the model and report were not ready within " +
                    std::to_string(std::chrono::duration_cast<std::chrono::seconds>(limit).count()) +
                    " s after the last field; every field is kept, resume the job to build them"});
  });
  recorder_->finish([this, epoch](Result<> r) {
    if (epoch != epoch_) return;
    completing_timer_.cancel();
    if (!r.ok()) {
      fault(r.error());
      return;
    }
    journal({JobEventKind::Complete, {}, {}, std::to_string(fields_done_) + " fields"});
    complete_state();
  });
}

void Sequencer::run_next_field() {
  if (next_ == fields_left_.size()) {
    complete_state();  // Execute is done: Completing
    return;
  }
  if (const auto problem = recorder_->storage_problem()) {
    // Nothing is measured that could not be stored: the job holds until space is back.
    logging::get("sequencer")->error("{}; holding before the next field", problem->to_string());
    stop_ = problem;
    journal({JobEventKind::Storage, {}, problem, problem->to_string()});
    const Transition t = machine_.command(PackMlCommand::Hold);
    if (t.accepted) enter(t);
    return;
  }
  const int id = fields_left_[next_];
  const config::FieldPlan* field = nullptr;
  for (const auto& f : plan_->fields) {
    if (f.id == id) field = &f;
  }
  field_running_ = true;
  current_field_ = id;
  journal({JobEventKind::FieldStarted, id, {}, "field " + std::to_string(id)});
  if (listener_) listener_(status());
  runner_.run(*plan_, *field, *recorder_, [this, id](Result<FieldResult> r) {
    field_running_ = false;
    if (!r.ok()) {
      if (r.error().status == FaultStatus::MeasurementVoid && machine_.state() == S::Execute &&
          ++voided_[id] <= kVoidedFieldRetries) {
        logging::get("sequencer")->warn("field {}: {}; measuring it again ({} of {})", id, r.error().to_string(), voided_[id],
                                        kVoidedFieldRetries);
        journal({JobEventKind::FieldVoid, id, r.error(), r.error().to_string()});
        run_next_field();
        return;
      }
      // Abandoned by an abort, which already makes the cell safe; any other error aborts.
      if (machine_.state() != S::Aborting && machine_.state() != S::Aborted) fault(r.error());
      return;
    }
    ++fields_done_;
    ++next_;
    field_finished();
  });
}

void Sequencer::field_finished() {
  if (listener_) listener_(status());
  switch (machine_.state()) {
    case S::Execute: run_next_field(); return;
    case S::Holding: complete_state(); return;
    case S::Stopping: stop_safely(); return;
    default: return;
  }
}

void Sequencer::make_all_safe(std::function<void(std::vector<Fault>)> done, std::function<void()> commanded) {
  // Every device at once, each with its own deadline, lamps first: a device that
  // does not answer never delays another's safe state. Once all have answered, the
  // lamps' read-back must show them off.
  struct Round {
    std::vector<Fault> problems;
    std::size_t pending = 0;
    std::function<void(std::vector<Fault>)> done;
  };
  auto round = std::make_shared<Round>();
  round->done = std::move(done);
  const std::vector<drivers::Device*> list = devices();
  round->pending = list.size() + 1;  // and one until every device has been commanded
  const auto note = [round](Fault problem) { round->problems.push_back(std::move(problem)); };
  const auto answered = [this, round, note] {
    if (--round->pending > 0) return;
    devices_.lamps.off(safe_soon(), [round, note](Result<drivers::LampReadback> r) {
      if (!r.ok()) {
        Fault off = r.error();
        off.detail = "not confirmed off: " + off.detail;
        note(std::move(off));
      }
      std::exchange(round->done, nullptr)(round->problems);
    });
  };
  for (drivers::Device* d : list) {
    d->make_safe(safe_soon(), [note, answered](Result<> r) {
      if (!r.ok()) note(r.error());
      answered();
    });
  }
  if (commanded) commanded();
  answered();
}

void Sequencer::journal(const JobEvent& event) {
  if (recorder_ == nullptr) return;
  // The journal is the record, not the safety: a full or failing disk is logged and
  // the sequencer goes on (the field that cannot be persisted fails by itself).
  try {
    recorder_->event(event);
  } catch (const std::exception& e) {
    logging::get("sequencer")->error("journal record '{}' not written: {}", to_string(event.kind), e.what());
  }
}

void Sequencer::bring_up(std::size_t index, std::function<void(std::optional<Fault>)> done) {
  const auto list = devices();
  if (index == list.size()) {
    done(std::nullopt);
    return;
  }
  drivers::Device* d = list[index];
  d->configure(soon(), [this, d, index, done = std::move(done)](Result<> configured) mutable {
    if (!configured.ok()) {
      done(configured.error());
      return;
    }
    d->activate(soon(), [this, index, done = std::move(done)](Result<> activated) mutable {
      if (!activated.ok()) {
        done(activated.error());
        return;
      }
      bring_up(index + 1, std::move(done));
    });
  });
}

}  // namespace thermocell::sequencer
