#include "controller/cell_controller.hpp"

#include <fmt/chrono.h>

#include <boost/asio/post.hpp>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <fstream>
#include <map>
#include <thread>

#include "config/load.hpp"
#include "core/logging.hpp"
#include "config/part_mesh.hpp"
#include "config/reach_check.hpp"

namespace thermocell::controller {
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

// Device operations take real time (a round trip, opening a camera), also when
// the daemon's clock runs faster: their slack is 30 s of real time, and each
// make-safe step's 5 s.
sequencer::FieldRunnerSettings runner_settings(const config::CellConfig& cell) {
  sequencer::FieldRunnerSettings s;
  s.intrinsics = cell.calibration.intrinsics;
  s.flange_from_cam = cell.calibration.flange_from_cam;
  s.margin = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(30.0 * cell.clock.scale));
  s.safe_margin = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(5.0 * cell.clock.scale));
  return s;
}

const std::map<std::string, PackMlCommand>& commands() {
  static const std::map<std::string, PackMlCommand> kCommands = {
      {"reset", PackMlCommand::Reset}, {"stop", PackMlCommand::Stop},   {"hold", PackMlCommand::Hold},
      {"unhold", PackMlCommand::Unhold}, {"abort", PackMlCommand::Abort}, {"clear", PackMlCommand::Clear}};
  return kCommands;
}

using plc::CommandResult;

// A refusal: the PLC sees `code` in its command result register, the operator the words.
CellController::Answer refused(CommandResult code, const std::string& why) {
  return {code, {{"ok", false}, {"error", why}}};
}
CellController::Answer refused(const std::string& why) { return refused(CommandResult::InvalidInState, why); }
CellController::Answer accepted(json body) {
  body["ok"] = true;
  return {CommandResult::Accepted, std::move(body)};
}

int worker_threads() {
  // Half the cores: the other half serve the camera stream, RSI and the loop.
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency() / 2));
}

}  // namespace

CellController::CellController(boost::asio::io_context& io, const config::CellConfig& cell, CellRuntime& runtime,
                               const Clock& clock)
    : io_(io),
      cell_(cell),
      runtime_(runtime),
      clock_(clock),
      store_(cell.storage.jobs_root),
      sequencer_(io, runtime.devices(), runner_settings(cell), clock),
      publish_timer_(io) {
  if (cell.plant.mqtt) mqtt_ = std::make_unique<MqttPublisher>(*cell.plant.mqtt, cell.name);
  sequencer_.on_change([this](const sequencer::SequencerStatus& s) {
    logging::get("controller")
        ->info("{}{}{}", to_string(s.state), s.current_field != 0 ? fmt::format(", field {}", s.current_field) : "",
               s.stop ? ", stop reason: " + s.stop->to_string() : "");
    publish();
    publish_to_plant(s);
  });
  runtime_.plc().set_command_handler([this](const drivers::PlcRequest& r) { return plc_command(r); });
  runtime_.plc().set_fault_handler([this](const Fault& e) { plc_heartbeat_lost(e); });
  publish();
  publish_to_plant(sequencer_.status());
}

CellController::~CellController() { publish_timer_.cancel(); }

namespace {

// A job's report.json; null when it has none yet, discarded when it does not parse.
json read_report(const Job& job) {
  const fs::path file = job.dir() / "report.json";
  if (!fs::exists(file)) return nullptr;
  std::ifstream in(file);
  return json::parse(in, nullptr, false);
}

// A job is open from Starting until it completes, stops or aborts; Held is open too
// (the job resumes on Unhold).
bool job_open(PackMlState s) {
  switch (s) {
    case PackMlState::Starting:
    case PackMlState::Execute:
    case PackMlState::Holding:
    case PackMlState::Held:
    case PackMlState::Unholding:
    case PackMlState::Suspending:
    case PackMlState::Suspended:
    case PackMlState::Unsuspending:
    case PackMlState::Completing: return true;
    default: return false;
  }
}

}  // namespace

// REGISTER_MAP.md: the heartbeat matters during a run. A PLC that connects after the
// daemon started, or stops beating while no job is open, raises warning bit 1 and
// nothing else: nothing moves, and the handshake (Reset first) must work once it beats.
void CellController::plc_heartbeat_lost(const Fault& e) {
  if (job_open(sequencer_.status().state)) {
    logging::get("plc")->error("{}; aborting the job to a safe state", e.to_string());
    sequencer_.fault(e);
    return;
  }
  if (!heartbeat_warned_) {
    logging::get("plc")->warn("{}; no job is open, so this is a warning (register 105 bit 1)", e.to_string());
  }
  heartbeat_warned_ = true;
  publish();
}

std::optional<std::string> CellController::interlock_problem() const {
  const drivers::Interlocks i = runtime_.plc().interlocks();
  if (i.all_ok()) return std::nullopt;
  return std::string("interlocks open:") + (i.door_closed ? "" : " cell door") + (i.safety_circuit_ok ? "" : " safety circuit");
}

// A job started on a stale PLC heartbeat would be aborted at the next check.
std::optional<std::string> CellController::job_start_problem() const {
  if (auto problem = interlock_problem()) return problem;
  if (runtime_.plc().heartbeat_stale()) return std::string("the PLC heartbeat (register 0) is stale");
  return std::nullopt;
}

json CellController::handle(const json& request) {
  if (!request.is_object() || !request.contains("command") || !request["command"].is_string()) {
    return refused("expected {\"command\": NAME, ...}").body;
  }
  const std::string name = request["command"].get<std::string>();
  const auto text = [&](const char* key) {
    return request.contains(key) && request[key].is_string() ? request[key].get<std::string>()
           : request.contains(key) && request[key].is_number_integer() ? std::to_string(request[key].get<int>())
                                                                       : std::string();
  };
  try {
    if (name == "status") return {{"ok", true}, {"status", status()}};
    if (name == "jobs") return jobs();
    if (name == "job") return job(text("job"));
    if (name == "start") return start(text("plan")).body;
    if (name == "resume") return resume(text("job")).body;
    if (name == "project") return project(request).body;
    if (name == "simulate") {
      const bool on = !request.contains("on") || request.value("on", true);
      if (const auto why = runtime_.simulate_fault(text("fault"), on)) return refused(*why).body;
      return {{"ok", true}};
    }
    const auto c = commands().find(name);
    if (c != commands().end()) return command(c->second).body;
  } catch (const std::exception& e) {
    logging::get("controller")->error("operator command {}: {}", name, e.what());
    return refused(e.what()).body;
  }
  return refused(CommandResult::Unknown,
                 "unknown command '" + name + "' (status, start, resume, stop, hold, unhold, abort, reset, clear, jobs, job, project)")
      .body;
}

CellController::Answer CellController::command(PackMlCommand c) {
  if (c == PackMlCommand::Reset) {
    if (const auto off = runtime_.lamps_unconfirmed_off()) {
      return refused(CommandResult::BlockedByInterlock,
                     "Reset refused: the lamps may be on (" + off->detail + "); waiting for the device to confirm an off");
    }
  }
  if (c == PackMlCommand::Reset || c == PackMlCommand::Unhold) {
    if (const auto problem = interlock_problem()) {
      return refused(CommandResult::BlockedByInterlock, std::string(to_string(c)) + " refused: " + *problem);
    }
  }
  const sequencer::Transition t = sequencer_.command(c);
  if (!t.accepted) return refused(t.reason);
  return accepted({{"state", std::string(to_string(t.to))}});
}

CellController::Answer CellController::start(const std::string& reference) {
  if (reference.empty()) return refused("start needs a plan: its number in the cell file, its name or a plan file");
  const config::PlanConfig* plan = nullptr;
  std::optional<config::PlanConfig> from_file;
  for (const auto& entry : cell_.plans) {
    if (std::to_string(entry.number) == reference || entry.plan.name == reference) plan = &entry.plan;
  }
  if (plan == nullptr) {
    if (!fs::exists(reference)) return refused("no plan '" + reference + "' in " + cell_.file.string() + " and no such file");
    from_file = config::load_plan(reference);
    plan = &*from_file;
  }
  if (state() != PackMlState::Idle) {
    return refused("Start is allowed only in Idle (now " + std::string(to_string(state())) + "): Reset first");
  }
  if (const auto full = free_space_problem(cell_.storage.jobs_root, cell_.storage.min_free_gb)) {
    return refused("Start refused: " + full->to_string());
  }
  // Before the job directory exists: a refused Start leaves nothing behind.
  if (const auto problem = job_start_problem()) return refused(CommandResult::BlockedByInterlock, "Start refused: " + *problem);
  std::vector<int> ids;
  for (const auto& f : plan->fields) ids.push_back(f.id);
  auto job = std::make_unique<Job>(store_.create(plan->file, plan->name, ids, clock_.now(), std::time(nullptr)));
  logging::get("controller")->info("job {}: plan '{}', {} fields", job->id(), plan->name, ids.size());
  return run_job(std::move(job), *plan, false);
}

CellController::Answer CellController::resume(const std::string& id) {
  if (id.empty()) return refused("resume needs a job id (thermocellctl jobs lists them)");
  if (state() != PackMlState::Idle) {
    return refused("resume is allowed only in Idle (now " + std::string(to_string(state())) + "): Reset first");
  }
  if (const auto full = free_space_problem(cell_.storage.jobs_root, cell_.storage.min_free_gb)) {
    return refused("resume refused: " + full->to_string());
  }
  auto job = std::make_unique<Job>(store_.open(id));
  if (job->finished()) return refused(CommandResult::NothingToResume, "job " + id + " is complete: nothing to resume");
  // The copy's relative paths (a mesh, overlays) are the original plan's.
  const config::PlanConfig plan = config::load_plan(job->dir() / "plan.yaml", job->plan_folder());
  logging::get("controller")->info("job {}: resuming, {} of {} fields already complete", id, job->completed_fields().size(),
                                   plan.fields.size());
  return run_job(std::move(job), plan, true);
}

CellController::Answer CellController::resume_plan(int plan_number) {
  const auto entry = std::find_if(cell_.plans.begin(), cell_.plans.end(),
                                  [&](const auto& e) { return e.number == plan_number; });
  if (entry == cell_.plans.end()) {
    return refused("no plan number " + std::to_string(plan_number) + " in " + cell_.file.string());
  }
  const std::vector<JobSummary> jobs = store_.list();  // oldest first
  const auto newest = std::find_if(jobs.rbegin(), jobs.rend(), [&](const JobSummary& j) {
    return j.resumable && j.plan_name == entry->plan.name;
  });
  if (newest == jobs.rend()) {
    return refused(CommandResult::NothingToResume, "nothing to resume: no resumable job of plan '" + entry->plan.name + "'");
  }
  return resume(newest->id);
}

// The worker marks each found defect along the line the projector draws on the
// part. Only while the cell stands with its devices up (Idle after Reset, or
// Complete): the projector is aligned, nothing moves, and no field needs the
// projector's marks. The next Start blanks it first; Reset, Stop and Abort blank it
// as they do any mark.
CellController::Answer CellController::project(const json& request) {
  const PackMlState now = state();
  if (now != PackMlState::Idle && now != PackMlState::Complete) {
    return refused("project is allowed in Idle or Complete (now " + std::string(to_string(now)) + ")");
  }
  drivers::ProjectorBank& projector = runtime_.projectors();
  if (request.value("off", false)) {
    projection_ = {{"state", "blanking"}};
    projector.blank(clock_.now() + std::chrono::seconds(10), [this](drivers::Result<> r) {
      projection_ = r.ok() ? json{{"state", "blank"}} : json{{"state", "failed"}, {"error", r.error().to_string()}};
    });
    return accepted({{"projection", "blank"}});
  }
  const std::string id = request.contains("job") && request["job"].is_string() ? request["job"].get<std::string>() : "";
  if (id.empty()) return refused("project needs a job id (thermocellctl jobs lists them)");
  const bool all = request.value("all", false);
  const bool one = request.contains("defect") && request["defect"].is_number_integer();
  if (all == one) return refused("project needs either a defect number or all (not both)");
  const Job job = store_.open(id);
  const json report = read_report(job);
  if (report.is_null()) return refused("job " + id + " has no report yet: nothing to project");
  if (report.is_discarded() || !report.contains("defects") || !report["defects"].is_array()) {
    return refused((job.dir() / "report.json").string() + " is not a report with a defect list");
  }
  std::vector<drivers::ProjectorBank::Figure> outlines;
  json ids = json::array();
  const bool several = projector.members().size() > 1;
  for (const json& d : report["defects"]) {
    const int defect = d.value("id", -1);
    if (one && defect != request["defect"].get<int>()) continue;
    if (!d.contains("outline_mm") || !d["outline_mm"].is_array() || d["outline_mm"].size() < 3) {
      if (one) return refused("defect " + std::to_string(defect) + " of job " + id + " has no outline in its report");
      continue;
    }
    drivers::ProjectorBank::Figure figure;
    // Which projector reaches the whole outline the reconstruction found on the
    // part's mesh (report.json outline_projector); a cell of one draws with it.
    if (several) {
      const json reach = d.value("outline_projector", json());
      if (!reach.is_object() || !reach.contains("projector")) {
        return refused("defect " + std::to_string(defect) + " of job " + id +
                       ": its report does not say which projector reaches its outline");
      }
      if (!reach["projector"].is_string()) {
        return refused("defect " + std::to_string(defect) + " of job " + id + ": " + reach.value("problem", std::string()));
      }
      figure.projector = reach["projector"].get<std::string>();
    }
    for (const json& p : d["outline_mm"]) {
      figure.points_in_part.emplace_back(p.at(0).get<double>(), p.at(1).get<double>(), p.at(2).get<double>());
    }
    figure.points_in_part.push_back(figure.points_in_part.front());  // the dialect's polyline is open: closed by its first point
    outlines.push_back(std::move(figure));
    ids.push_back(defect);
  }
  if (outlines.empty()) {
    return refused(one ? "job " + id + " has no defect " + std::to_string(request["defect"].get<int>())
                       : "job " + id + " has no defect with an outline");
  }
  projection_ = {{"job", id}, {"defects", ids}, {"state", "drawing"}};
  projector.draw(std::move(outlines), clock_.now() + std::chrono::seconds(30), [this, id](drivers::Result<> r) {
    if (r.ok()) {
      projection_["state"] = "lit";
      return;
    }
    logging::get("controller")->error("projecting the outlines of job {}: {}", id, r.error().to_string());
    projection_["state"] = "failed";
    projection_["error"] = r.error().to_string();
  });
  logging::get("controller")->info("job {}: projecting the outlines of defects {}", id, ids.dump());
  return accepted({{"projection", projection_}});
}

CellController::Answer CellController::run_job(std::unique_ptr<Job> job, const config::PlanConfig& plan, bool resumed) {
  if (const auto problem = job_start_problem()) {
    return refused(CommandResult::BlockedByInterlock, std::string(resumed ? "resume" : "Start") + " refused: " + *problem);
  }

  std::erase_if(retired_, [](const auto& pool) { return pool->idle(); });
  if (reconstruction_ && !reconstruction_->idle()) {
    logging::get("controller")->warn("the last job's model is still being built; it goes on beside the new job");
    retired_.push_back(std::move(reconstruction_));
  }
  reconstruction_.reset();
  recorder_.reset();
  if (!projection_.is_null()) {
    // Queued before the field's first mark: the projector answers one command at a time.
    runtime_.projectors().blank(clock_.now() + std::chrono::seconds(10), [](drivers::Result<> r) {
      if (!r.ok()) logging::get("controller")->warn("the outlines were not blanked before the job: {}", r.error().to_string());
    });
    projection_ = nullptr;
  }
  job_ = std::move(job);
  plan_ = plan;
  // The part is meshed on a worker: the loop goes on, and a part that cannot be
  // meshed (a corrupt mesh file) aborts the job as soon as it is known.
  reconstruction_ = std::make_unique<ReconstructionPool>(
      config::pipeline_settings(*plan_, config::projector_sites(cell_.projectors)), [part = plan_->part] { return config::build_part_mesh(part); }, cell_.calibration.intrinsics, worker_threads(),
      [this, id = job_->id()](const std::string& reason) {
        boost::asio::post(io_, [this, id, reason] {
          if (job_ && job_->id() == id) sequencer_.fault(Fault{FaultSource::Reconstruction, FaultStatus::Refused, reason});
        });
      });
  if (board_ != nullptr) {
    reconstruction_->set_preview_sink(job_->id(), [board = board_](std::shared_ptr<const ModelPreview> p) { board->preview.set(std::move(p)); });
  }
  RecorderOptions options;
  options.intrinsics = cell_.calibration.intrinsics;
  options.reconstruction = reconstruction_.get();
  options.plan = &*plan_;
  options.io = &io_;
  options.truth = runtime_.truth_scene();
  if (options.truth != nullptr) {
    options.true_cam_from_part = [this](const sequencer::FieldResult& f) { return runtime_.true_cam_from_part(f); };
  }
  options.device_statistics = [this] { return runtime_.statistics(); };
  options.setup = [this] { return runtime_.setup(); };
  options.three_js = cell_.web ? cell_.web->three_js : config::WebConfig{}.three_js;
  options.report_pdf = cell_.storage.report_pdf;
  options.min_free_gb = cell_.storage.min_free_gb;
  recorder_ = std::make_unique<StoreRecorder>(*job_, clock_, options);
  const sequencer::Transition selected = sequencer_.select(*plan_, *recorder_);
  if (!selected.accepted) return refused(selected.reason);
  const sequencer::Transition t = sequencer_.command(PackMlCommand::Start);
  if (!t.accepted) return refused(t.reason);
  return accepted({{"job", job_->id()}, {"resumed", resumed}, {"state", std::string(to_string(t.to))}});
}

json CellController::status() const {
  const sequencer::SequencerStatus s = sequencer_.status();
  json out = {{"state", std::string(to_string(s.state))},
              {"phase", std::string(sequencer::to_string(s.phase))},
              {"current_field", s.current_field},
              {"fields_done", s.fields_done},
              {"fields_total", s.fields_total},
              {"stop_reason", s.stop_reason()}};
  if (s.stop) {
    out["stop_source"] = std::string(to_string(s.stop->source));
    out["stop_status"] = std::string(to_string(s.stop->status));
  }
  const drivers::Interlocks i = runtime_.plc().interlocks();
  out["interlocks"] = {{"door_closed", i.door_closed}, {"safety_circuit_ok", i.safety_circuit_ok}};
  out["plc_heartbeat_stale"] = runtime_.plc().heartbeat_stale();
  const drivers::LampReadback lamps = runtime_.lamp_readback();
  out["lamps"] = {{"commanded_pct", lamps.commanded_pct}, {"measured_pct", lamps.measured_pct},
                  {"over_temperature", lamps.over_temperature}};
  if (const auto off = runtime_.lamps_unconfirmed_off()) out["alarms"].push_back("lamps: " + off->detail);
  // In a dry run, the simulated device's own view: what tests check "lamps off" by.
  if (const sim::LampSimulator* device = runtime_.lamp_simulator()) {
    out["simulation"]["lamps"] = {{"setpoint_pct", device->commanded_pct()}, {"radiated_pct", device->radiated_pct()},
                                  {"watchdog_trips", device->watchdog_trips()}};
  }
  if (runtime_.projector_simulator(0) != nullptr) {
    json lines = json::array();
    for (const sim::LitPolyline& line : runtime_.lit_polylines()) {
      json points = json::array();
      for (const Eigen::Vector3d& p : line.points_in_part) points.push_back({p.x(), p.y(), p.z()});
      lines.push_back({{"projector", cell_.projectors[line.projector].name}, {"points", std::move(points)}});
    }
    out["simulation"]["projector"] = {{"lit_marks", runtime_.lit_marks().size()}, {"lit_polylines", std::move(lines)}};
  }
  if (job_) {
    out["job"] = job_->id();
    out["job_dir"] = fs::absolute(job_->dir()).string();
    out["plan"] = plan_ ? plan_->name : "";
    if (fs::exists(job_->dir() / "report.json")) out["report"] = fs::absolute(job_->dir() / "report.json").string();
  }
  if (recorder_ && recorder_->defects_reported()) out["defects"] = *recorder_->defects_reported();
  // What was projected last: it stays lit only while the cell stands.
  if (!projection_.is_null() && (s.state == PackMlState::Idle || s.state == PackMlState::Complete)) {
    out["projection"] = projection_;
  }
  if (reconstruction_) out["fields_reconstructed"] = reconstruction_->fields_reconstructed();
  if (mqtt_) out["plant"]["mqtt"] = mqtt_->status();
  return out;
}

json CellController::jobs() const {
  json list = json::array();
  for (const JobSummary& j : store_.list()) {
    json entry = {{"id", j.id}, {"plan", j.plan_name}, {"last_event", j.last_event}, {"fields_total", j.fields_total},
                  {"fields_complete", j.fields_complete}, {"resumable", j.resumable}};
    if (!j.damaged.empty()) entry["damaged"] = j.damaged;
    list.push_back(std::move(entry));
  }
  return {{"ok", true}, {"jobs", list}};
}

json CellController::job(const std::string& id) const {
  if (id.empty()) return refused("job needs a job id").body;
  const Job j = store_.open(id);
  json out = {{"ok", true}, {"id", j.id()}, {"dir", fs::absolute(j.dir()).string()}, {"last_event", j.last_event()},
              {"fields_complete", j.completed_fields()}};
  if (json report = read_report(j); !report.is_null()) out["report"] = std::move(report);
  return out;
}

plc::CommandResult CellController::plc_command(const drivers::PlcRequest& request) {
  Answer answer;
  switch (request.command) {
    case PackMlCommand::Start: answer = start(std::to_string(request.plan_number)); break;
    case PackMlCommand::Resume: answer = resume_plan(request.plan_number); break;
    case PackMlCommand::Reset:
    case PackMlCommand::Stop:
    case PackMlCommand::Hold:
    case PackMlCommand::Unhold:
    case PackMlCommand::Abort:
    case PackMlCommand::Clear: answer = command(request.command); break;
    default: return plc::CommandResult::Unknown;
  }
  if (answer.result != CommandResult::Accepted) {
    logging::get("plc")->warn("PLC {} refused: {}", to_string(request.command), answer.body.value("error", ""));
  }
  return answer.result;
}

namespace {
std::string utc_now() { return fmt::format("{:%FT%TZ}", fmt::gmtime(std::chrono::system_clock::to_time_t(std::chrono::system_clock::now()))); }
}  // namespace

// README "Results to the plant" names these payloads.
void CellController::publish_to_plant(const sequencer::SequencerStatus& s) {
  if (!mqtt_) return;
  json state = {{"cell", cell_.name},
                {"state", std::string(to_string(s.state))},
                {"field", s.current_field},
                {"fields_done", s.fields_done},
                {"fields_total", s.fields_total},
                {"job", job_ ? json(job_->id()) : json(nullptr)},
                {"plan", plan_ ? json(plan_->name) : json(nullptr)},
                {"stop_reason", s.stop ? json(s.stop->to_string()) : json(nullptr)},
                {"time", utc_now()}};
  mqtt_->publish_state(state);
  if (s.state != PackMlState::Complete || !job_) return;
  const json report = read_report(*job_);
  if (!report.is_object() || !report.contains("defects") || !report["defects"].is_array()) {
    logging::get("plant")->error("job {}: no readable report.json; no result is published", job_->id());
    return;
  }
  json defects = json::array();
  for (const json& d : report["defects"]) {
    const json estimate = d.value("depth_estimate", json::object());
    defects.push_back({{"id", d.value("id", -1)},
                       {"centroid_mm", d.value("centroid_mm", json())},
                       {"equivalent_diameter_mm", d.value("equivalent_diameter_mm", json())},
                       {"depth_mm", estimate.value("depth_mm", json())},
                       {"depth_uncertainty_mm", estimate.value("uncertainty_mm", json())},
                       {"kind", estimate.value("kind", json())}});
  }
  json result = {{"cell", cell_.name},
                 {"job", job_->id()},
                 {"plan", plan_ ? plan_->name : std::string()},
                 {"result", defects.empty() ? "pass" : "defects_found"},
                 {"defect_count", defects.size()},
                 {"defects", std::move(defects)},
                 {"report", fs::absolute(job_->dir() / "report.json").string()},
                 {"time", utc_now()}};
  mqtt_->publish_result(result);
}

void CellController::publish() {
  const sequencer::SequencerStatus s = sequencer_.status();
  drivers::CellStatus status;
  status.state = s.state;
  status.stop_reason = s.stop ? plc::stop_reason_code(s.stop->source) : 0;
  const bool heartbeat_stale = runtime_.plc().heartbeat_stale();
  if (!heartbeat_stale) heartbeat_warned_ = false;
  status.warnings = static_cast<std::uint16_t>((runtime_.plc().interlocks().all_ok() ? 0 : plc::kWarningInterlocksOpen) |
                                               (heartbeat_stale ? plc::kWarningPlcHeartbeatStale : 0) |
                                               (runtime_.lamps_unconfirmed_off() ? plc::kWarningLampsOffUnconfirmed : 0));
  status.current_field = static_cast<std::uint16_t>(s.current_field);
  status.total_fields = static_cast<std::uint16_t>(s.fields_total);
  if (s.state == PackMlState::Complete && recorder_ && recorder_->defects_reported()) {
    const int defects = *recorder_->defects_reported();
    status.job_result = defects > 0 ? plc::JobResult::DefectsFound : plc::JobResult::Pass;
    status.defect_count = static_cast<std::uint16_t>(defects);
  } else if (s.state == PackMlState::Aborted) {
    status.job_result = plc::JobResult::Aborted;
  }
  runtime_.plc().publish(status);
  // The status block is also refreshed on its own, so its heartbeat keeps moving.
  publish_timer_.expires_after(std::chrono::milliseconds(100));
  publish_timer_.async_wait([this](const boost::system::error_code& ec) {
    if (!ec) publish();
  });
}

}  // namespace thermocell::controller
