// thermocell-sim: the device simulators from the command line, for integrators
// and for poking a running daemon.
//   thermocell-sim plc reset|start|resume|stop|hold|unhold|abort|clear|status --port P [--host H] [--plan N]
//   thermocell-sim lamps --map config/lamps/thyristor-setpoint.yaml --port P [--host H] [--record FILE]
//                        (until Ctrl-C; FILE gets a JSON line whenever the power changes)
//   thermocell-sim robot --cell config/cells/demo.yaml   (the cell's robot link and scene, until Ctrl-C)
//   thermocell-sim grade --scene SCENE.yaml --report JOB/report.json [--json-lines]
//                        (the report graded against the scene's truth, from the two files)
//   thermocell-sim pod --cell CELL --plan PLAN --inserts N --seed S --out DIR [--threads T]
//                        (the plan's model-assisted POD study: DIR/pod.csv, pod.json, plots/*.png)
//   thermocell-sim pod --from-jobs JOB... --standard CERTIFICATE --out DIR
//                        (the same analysis on jobs measured on a certified reference standard)
//   thermocell-sim pod-compare --job JOB --cell CELL
//                        (a dry run's job of CELL's scene against the same scene made in memory:
//                        each planted defect's a-hat both ways, and each layer's noise)
// Exit codes: 0 done (a command acknowledged and accepted), 2 bad input or no
// connection, 3 a command refused or not acknowledged.
#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <thread>
#include <unistd.h>

#include "config/load.hpp"
#include "config/part_mesh.hpp"
#include "config/standard.hpp"
#include "controller/job_store.hpp"
#include "core/clock.hpp"
#include "core/durable_file.hpp"
#include "core/error.hpp"
#include "core/logging.hpp"
#include "reconstruction/geometry/frames.hpp"
#include "reconstruction/pipeline/field_io.hpp"
#include "sim/lamps/lamp_simulator.hpp"
#include "sim/plc/plc_simulator.hpp"
#include "sim/pod/pod_plots.hpp"
#include "sim/pod/pod_study.hpp"
#include "sim/robot/robot_simulator.hpp"
#include "sim/truth/grader.hpp"

namespace {

constexpr int kBadInput = 2;
constexpr int kRefused = 3;

nlohmann::json status_json(const thermocell::plc::StatusBlock& s) {
  return {{"state", std::string(thermocell::to_string(s.state))},
          {"acknowledged_sequence", s.acknowledged_sequence},
          {"command_result", std::string(thermocell::plc::to_string(s.command_result))},
          {"stop_reason", s.stop_reason},
          {"warnings", s.warnings},
          {"current_field", s.current_field},
          {"total_fields", s.total_fields},
          {"job_result", std::string(thermocell::plc::to_string(s.job_result))},
          {"defect_count", s.defect_count},
          {"heartbeat", s.heartbeat}};
}

int plc_command(const std::string& action, const std::string& host, int port, int plan, bool door, bool safety) {
  using thermocell::PackMlCommand;
  static const std::map<std::string, PackMlCommand> kCommands = {
      {"reset", PackMlCommand::Reset}, {"start", PackMlCommand::Start},   {"stop", PackMlCommand::Stop},
      {"hold", PackMlCommand::Hold},   {"unhold", PackMlCommand::Unhold}, {"abort", PackMlCommand::Abort},
      {"clear", PackMlCommand::Clear}, {"resume", PackMlCommand::Resume}};
  try {
    thermocell::sim::PlcSimulator plc(host, static_cast<std::uint16_t>(port));
    plc.connect();
    if (action == "status") {
      std::cout << status_json(plc.status()).dump(2) << "\n";
      return 0;
    }
    plc.set_interlocks(door, safety);
    if (plan > 0) plc.set_plan(static_cast<std::uint16_t>(plan));
    const auto answer = plc.command(kCommands.at(action));
    nlohmann::json out = {{"command", action}, {"sequence", answer.sequence}, {"acknowledged", answer.acknowledged},
                          {"result", std::string(thermocell::plc::to_string(answer.result))},
                          {"status", status_json(plc.status())}};
    std::cout << out.dump(2) << "\n";
    return answer.acknowledged && answer.result == thermocell::plc::CommandResult::Accepted ? 0 : kRefused;
  } catch (const std::exception& e) {
    std::cerr << "thermocell-sim plc: " << e.what() << "\n";
    return kBadInput;
  }
}

// Blocks SIGINT and SIGTERM (before `start` creates threads, so they inherit the
// mask), starts the simulator and waits for one of them.
template <class Start>
void serve_until_signal(Start start) {
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  start();
  int received = 0;
  sigwait(&signals, &received);
}

// The device's own record, for tests that must see the lamps from outside the
// daemon (a Modbus read would itself feed the device's watchdog): a line whenever
// the setpoint, the radiated power or the watchdog trips change, and every 500 ms.
class LampRecorder {
 public:
  LampRecorder(const thermocell::sim::LampSimulator& lamps, const std::string& file) : lamps_(lamps), out_(file) {
    if (!out_) throw std::runtime_error("cannot write the record " + file);
    thread_ = std::thread([this] { run(); });
  }
  ~LampRecorder() {
    running_ = false;
    thread_.join();
  }

 private:
  void run() {
    const auto start = std::chrono::steady_clock::now();
    auto last_line = start - std::chrono::hours(1);
    nlohmann::json last;
    while (running_) {
      const auto now = std::chrono::steady_clock::now();
      const nlohmann::json sample = {{"commanded_pct", std::round(lamps_.commanded_pct() * 100) / 100},
                                     {"radiated_pct", std::round(lamps_.radiated_pct() * 100) / 100},
                                     {"watchdog_trips", lamps_.watchdog_trips()}};
      if (sample != last || now - last_line > std::chrono::milliseconds(500)) {
        nlohmann::json line = sample;
        line["t_ms"] = std::chrono::duration_cast<std::chrono::milliseconds>(now - start).count();
        line["telegrams"] = lamps_.telegrams();
        out_ << line.dump() << std::endl;
        last = sample;
        last_line = now;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }

  const thermocell::sim::LampSimulator& lamps_;
  std::ofstream out_;
  std::atomic<bool> running_{true};
  std::thread thread_;
};

int lamps_command(const std::string& map_file, const std::string& host, int port, const std::string& record) {
  try {
    const thermocell::SteadyClock clock;
    thermocell::sim::LampSimulator lamps(thermocell::config::load_lamp_registers(map_file), host,
                                         static_cast<std::uint16_t>(port), clock);
    std::optional<LampRecorder> recorder;
    serve_until_signal([&] {
      lamps.start();
      if (!record.empty()) recorder.emplace(lamps, record);
      std::cerr << "thermocell-sim lamps: serving " << map_file << " on " << host << ":" << lamps.port()
                << "; Ctrl-C ends it\n";
    });
    std::cerr << "thermocell-sim lamps: " << lamps.telegrams() << " telegrams, " << lamps.watchdog_trips()
              << " watchdog trips\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "thermocell-sim lamps: " << e.what() << "\n";
    return kBadInput;
  }
}

int robot_command(const std::string& cell_file) {
  try {
    const thermocell::config::CellConfig cell = thermocell::config::load_cell(cell_file);
    if (cell.robot.mode != thermocell::config::DeviceMode::Simulated || !cell.scene) {
      std::cerr << "thermocell-sim robot: " << cell_file << ": devices.robot must be simulated, with simulation.scene\n";
      return kBadInput;
    }
    const thermocell::ScaledClock clock(cell.clock.scale);
    thermocell::sim::RobotSimulatorOptions options;
    options.link = cell.robot;
    options.robot = cell.scene->robot;
    options.error = cell.scene->robot_error;
    options.seed = cell.scene->seed;
    options.home = thermocell::from_kuka({1000, 0, 1200, 180, 0, 180});
    thermocell::sim::RobotSimulator robot(options, clock);
    serve_until_signal([&] {
      robot.start();
      std::cerr << "thermocell-sim robot: EKI port " << robot.eki_port() << ", RSI to " << cell.robot.rsi.to_string()
                << " every " << cell.robot.rsi_cycle_ms << " ms, clock x" << clock.scale() << "; Ctrl-C ends it\n";
    });
    const auto s = robot.status();
    nlohmann::json out = {{"moves_received", s.moves_received}, {"moves_completed", s.moves_completed},
                          {"rsi_packets_sent", s.rsi_packets_sent}, {"rsi_answers", s.rsi_answers},
                          {"rsi_delay", s.rsi_delay}, {"rsi_timed_out", s.rsi_timed_out},
                          {"eki_connections", s.eki_connections}, {"eki_errors", s.eki_errors}};
    std::cout << out.dump(2) << "\n";
    robot.stop();
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "thermocell-sim robot: " << e.what() << "\n";
    return kBadInput;
  }
}

}  // namespace

int grade_command(const std::string& scene_file, const std::string& report_file, bool json_lines) {
  try {
    const thermocell::config::SceneConfig scene = thermocell::config::load_scene(scene_file);
    std::ifstream in(report_file, std::ios::binary);
    if (!in) throw std::runtime_error(report_file + ": cannot be read");
    nlohmann::json report;
    try {
      report = nlohmann::json::parse(in);
    } catch (const nlohmann::json::exception& e) {
      throw std::runtime_error(report_file + ": not JSON (" + e.what() + ")");
    }
    const nlohmann::json grade = thermocell::sim::grade_report(scene, report);
    std::cout << (json_lines ? thermocell::sim::grade_json_lines(grade) : grade.dump(1) + "\n");
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "thermocell-sim grade: " << e.what() << "\n";
    return kBadInput;
  }
}

// The plan the study is of: a file, or a plan of the cell by its number or name.
thermocell::config::PlanConfig study_plan(const thermocell::config::CellConfig& cell, const std::string& plan) {
  for (const auto& entry : cell.plans) {
    if (std::to_string(entry.number) == plan || entry.plan.name == plan) return entry.plan;
  }
  if (!std::filesystem::exists(plan))
    throw thermocell::Error(plan + ": no such plan file, nor a plan of " + cell.file.string());
  return thermocell::config::load_plan(plan);
}

// One line a panel on a terminal's same line, or at every tenth of the study elsewhere.
void show_progress(std::size_t done, std::size_t total, std::chrono::steady_clock::time_point started) {
  static std::size_t last_tenth = 0;
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  const double left_min = done > 0 ? elapsed * static_cast<double>(total - done) / static_cast<double>(done) / 60 : 0;
  constexpr int kBar = 30;
  const int filled = static_cast<int>(kBar * done / std::max<std::size_t>(total, 1));
  const std::string line =
      fmt::format("POD study [{}{}] {}/{} inserts, {:.1f} min, about {:.1f} min left", std::string(filled, '#'),
                  std::string(kBar - filled, '-'), done, total, elapsed / 60, left_min);
  if (isatty(STDERR_FILENO)) {
    std::cerr << "\r" << line << (done == total ? "\n" : "") << std::flush;
  } else if (const std::size_t tenth = 10 * done / std::max<std::size_t>(total, 1);
             tenth > last_tenth || done == total) {
    last_tenth = tenth;
    std::cerr << line << "\n";
  }
}

// A study reconstructs thousands of fields: the pipeline's line per field would
// bury the progress; warnings and errors still show.
void quiet_logging() {
  thermocell::logging::Settings quiet;
  quiet.level = spdlog::level::warn;
  thermocell::logging::setup(quiet);
}

// pod.csv, pod.json and the plots of every band into `out`; the analysis as written.
nlohmann::json write_study(const thermocell::sim::PodStudy& study, const std::filesystem::path& out) {
  namespace fs = std::filesystem;
  fs::create_directories(out / "plots");
  nlohmann::json result = thermocell::sim::analyse_pod_study(study);
  // The study names its files relative to its own folder, so that it can be moved
  // and shipped with them.
  for (const char* key : {"cell", "plan", "scene", "certificate"}) {
    if (!result["study"].contains(key) || !result["study"][key].is_string()) continue;
    const std::string file = result["study"][key];
    if (!file.empty()) result["study"][key] = fs::relative(fs::absolute(file), fs::absolute(out)).generic_string();
  }
  thermocell::write_atomically(out / "pod.csv", thermocell::sim::pod_csv(study));
  for (nlohmann::json& band : result["bands"]) {
    const std::string kind = band["kind"];
    const double from = band["depth_mm"][0], to = band["depth_mm"][1];
    std::vector<thermocell::pod::Observation> data;
    for (const auto& i : study.inserts) {
      if (thermocell::config::to_string(i.defect.kind) == kind && i.defect.depth_mm >= from && i.defect.depth_mm < to)
        data.push_back({i.defect.size_mm, i.a_hat, i.hit});
    }
    const std::string name = fmt::format("{}_{:.1f}-{:.1f}mm", kind, from, to);
    const std::string title = fmt::format("{}, depth {:.1f}-{:.1f} mm", kind, from, to);
    const auto hit_miss = thermocell::pod::fit_hit_miss(data);
    const auto ahat = thermocell::pod::fit_ahat_vs_a(data, study.limits);
    const std::vector<std::pair<std::string, cv::Mat>> plots = {
        {name + "_pod_hitmiss.png", thermocell::sim::plot_pod_curve(hit_miss, data, title + ", hit/miss")},
        {name + "_pod_ahat.png", thermocell::sim::plot_pod_curve(ahat, data, title + ", from a-hat")},
        {name + "_ahat_vs_a.png", thermocell::sim::plot_ahat_vs_a(ahat, data, study.limits, title)}};
    for (const auto& [file, image] : plots) {
      if (!cv::imwrite((out / "plots" / file).string(), image, {cv::IMWRITE_PNG_COMPRESSION, 9}))
        throw thermocell::Error((out / "plots" / file).string() + ": cannot be written");
      band["plots"].push_back("plots/" + file);
    }
  }
  thermocell::write_atomically(out / "pod.json", result.dump(2) + "\n");
  return result;
}

int pod_command(const std::string& cell_file, const std::string& plan_name, int inserts, std::uint64_t seed,
                int threads, const std::filesystem::path& out) {
  try {
    quiet_logging();
    const thermocell::config::CellConfig cell = thermocell::config::load_cell(cell_file);
    const thermocell::config::PlanConfig plan = study_plan(cell, plan_name);
    thermocell::sim::PodStudySettings settings;
    settings.inserts_per_kind = inserts;
    settings.seed = seed;
    settings.threads = threads;
    const auto started = std::chrono::steady_clock::now();
    settings.progress = [started](std::size_t done, std::size_t total) { show_progress(done, total, started); };
    std::filesystem::create_directories(out);
    const thermocell::sim::PodStudy study = thermocell::sim::run_pod_study(cell, plan, settings);
    const nlohmann::json result = write_study(study, out);
    std::cout << nlohmann::json{{"inserts", study.inserts.size()},
                                {"panels", study.panels},
                                {"fields", study.fields},
                                {"false_calls_per_m2", result["false_calls"]["per_m2"]},
                                {"seconds", study.seconds},
                                {"pod", (out / "pod.json").string()}}
                     .dump()
              << "\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "\nthermocell-sim pod: " << e.what() << "\n";
    return kBadInput;
  }
}

// A stored job re-processed by the cell's pipeline, as thermocell-recon job does.
// The summary's layers point into the pipeline's model: the pipeline stays with it.
struct Reprocessed {
  thermocell::config::PlanConfig plan;
  thermocell::Mesh mesh;
  thermocell::PipelineSettings settings;
  std::unique_ptr<thermocell::ReconstructionPipeline> pipeline;
  thermocell::ReconstructionSummary summary;
};

Reprocessed reprocess(const std::filesystem::path& job_dir) {
  if (!std::filesystem::exists(job_dir / "journal.jsonl")) {
    throw thermocell::Error(job_dir.string() + ": not a job folder (no journal.jsonl)");
  }
  const thermocell::controller::Job job(job_dir, job_dir.filename().string(), true);
  const std::set<int> fields = job.completed_fields();
  if (fields.empty()) throw thermocell::Error(job_dir.string() + ": no field is journaled complete");
  Reprocessed r;
  r.plan = thermocell::config::load_plan(job_dir / "plan.yaml", job.plan_folder());
  r.mesh = thermocell::config::build_part_mesh(r.plan.part);
  r.settings = thermocell::config::pipeline_settings(r.plan);
  const auto first = thermocell::read_field(job_dir / "fields" / std::to_string(*fields.begin()));
  r.pipeline = std::make_unique<thermocell::ReconstructionPipeline>(r.mesh, first.camera.intrinsics, r.settings);
  for (const int id : fields) r.pipeline->add_field(job_dir / "fields" / std::to_string(id));
  r.summary = r.pipeline->finish();
  return r;
}

// The same analysis on measured data: jobs on a certified reference standard, each
// certified insert an observation of every job (â and hit as a study scores them).
int pod_from_jobs_command(const std::vector<std::string>& jobs, const std::string& standard_file,
                          const std::filesystem::path& out) {
  try {
    quiet_logging();
    const thermocell::config::StandardCertificate standard = thermocell::config::load_standard(standard_file);
    thermocell::config::SceneConfig block;
    block.name = standard.id;
    block.part = standard.part;
    block.material = standard.material;
    block.defects = standard.inserts;
    thermocell::sim::PodStudy study;
    double quietest = std::numeric_limits<double>::infinity();
    double threshold_sigma = thermocell::DefectOptions{}.threshold_sigma;
    const auto started = std::chrono::steady_clock::now();
    for (std::size_t j = 0; j < jobs.size(); ++j) {
      const Reprocessed r = reprocess(jobs[j]);
      threshold_sigma = r.settings.defects.threshold_sigma;
      const thermocell::sim::PodSignals s = thermocell::sim::pod_signals(r.mesh, r.summary, block, r.settings.defects);
      for (std::size_t i = 0; i < standard.inserts.size(); ++i) {
        study.inserts.push_back({standard.inserts[i], static_cast<int>(j), s.a_hat[i], s.best_frequency_hz[i],
                                 static_cast<bool>(s.hit[i])});
      }
      study.false_calls += s.false_calls;
      study.sound_area_m2 += s.sound_area_m2;
      study.fields += static_cast<int>(r.summary.fields.size());
      quietest = std::min(quietest, s.quietest_sigma_rad);
    }
    study.panels = static_cast<int>(jobs.size());
    study.limits = thermocell::sim::pod_limits(threshold_sigma, quietest);
    study.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    study.provenance = {{"standard", standard.id},
                        {"certificate", standard.file.string()},
                        {"jobs", jobs},
                        {"date", thermocell::sim::utc_now()},
                        {"seed", 0},
                        {"inserts_per_kind", 0},
                        {"scene", "measured: the reference standard " + standard.id},
                        {"images", "measured (the jobs' stored fields)"}};
    const nlohmann::json result = write_study(study, out);
    std::cout << nlohmann::json{{"jobs", jobs.size()},
                                {"observations", study.inserts.size()},
                                {"hits", std::count_if(study.inserts.begin(), study.inserts.end(),
                                                       [](const auto& i) { return i.hit; })},
                                {"false_calls", study.false_calls},
                                {"pod", (out / "pod.json").string()}}
                     .dump()
              << "\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "thermocell-sim pod --from-jobs: " << e.what() << "\n";
    return kBadInput;
  }
}

// The study's shortcut against a full dry run: the job's stored fields and the same
// scene's fields made in memory, both through the cell's pipeline, scored alike.
int pod_compare_command(const std::filesystem::path& job_dir, const std::string& cell_file) {
  using nlohmann::json;
  try {
    quiet_logging();
    const thermocell::config::CellConfig cell = thermocell::config::load_cell(cell_file);
    if (!cell.scene) throw thermocell::Error(cell_file + ": the cell simulates nothing: no scene to compare with");
    const Reprocessed job = reprocess(job_dir);
    const thermocell::config::PlanConfig& plan = job.plan;
    const thermocell::Mesh& mesh = job.mesh;
    const thermocell::PipelineSettings& settings = job.settings;
    const auto measured = thermocell::sim::pod_signals(mesh, job.summary, *cell.scene, settings.defects);
    const auto memory = thermocell::sim::in_memory_signals(cell, plan, *cell.scene, mesh);
    std::vector<double> log_ratios;
    int hits_agree = 0;
    for (std::size_t i = 0; i < cell.scene->defects.size(); ++i) {
      const auto& d = cell.scene->defects[i];
      const double ratio = measured.a_hat[i] > 0 ? memory.a_hat[i] / measured.a_hat[i] : NAN;
      // Defects the noise hides say nothing of the signal: only those above the noise floor.
      if (measured.a_hat[i] > 3 && std::isfinite(ratio)) log_ratios.push_back(std::log(ratio));
      hits_agree += measured.hit[i] == memory.hit[i];
      std::cout << json{{"defect", d.id},
                        {"kind", thermocell::config::to_string(d.kind)},
                        {"diameter_mm", d.size_mm},
                        {"depth_mm", d.depth_mm},
                        {"a_hat_dry_run", measured.a_hat[i]},
                        {"a_hat_in_memory", memory.a_hat[i]},
                        {"ratio", std::isfinite(ratio) ? json(ratio) : json(nullptr)},
                        {"hit_dry_run", static_cast<bool>(measured.hit[i])},
                        {"hit_in_memory", static_cast<bool>(memory.hit[i])}}
                       .dump()
                << "\n";
    }
    for (std::size_t l = 0; l < measured.layer_sigma_rad.size() && l < memory.layer_sigma_rad.size(); ++l) {
      std::cout << json{{"layer_hz", settings.frequencies_hz[l]},
                        {"sigma_rad_dry_run", measured.layer_sigma_rad[l]},
                        {"sigma_rad_in_memory", memory.layer_sigma_rad[l]},
                        {"ratio", memory.layer_sigma_rad[l] / measured.layer_sigma_rad[l]}}
                       .dump()
                << "\n";
    }
    double mean = 0;
    for (const double r : log_ratios) mean += r / static_cast<double>(log_ratios.size());
    double spread = 0;
    for (const double r : log_ratios)
      spread += (r - mean) * (r - mean) / std::max<double>(1, static_cast<double>(log_ratios.size()) - 1);
    std::cout << json{{"defects_compared", log_ratios.size()},      {"a_hat_ratio_geometric_mean", std::exp(mean)},
                      {"a_hat_ratio_spread", std::sqrt(spread)},    {"hits_agree", hits_agree},
                      {"defects", cell.scene->defects.size()},      {"false_calls_dry_run", measured.false_calls},
                      {"false_calls_in_memory", memory.false_calls}}
                     .dump()
              << "\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "thermocell-sim pod-compare: " << e.what() << "\n";
    return kBadInput;
  }
}

int main(int argc, char** argv) {
  CLI::App app{"thermocell-sim: device simulators speaking the real protocols"};
  app.require_subcommand(1);
  std::string host = "127.0.0.1";
  int port = 0;

  CLI::App* plc = app.add_subcommand("plc", "play the cell PLC against thermocell's Modbus server");
  std::string action;
  int plan = 0;
  bool no_door = false, no_safety = false;
  plc->add_option("action", action, "reset, start, resume, stop, hold, unhold, abort, clear or status")
      ->required()
      ->check(CLI::IsMember({"reset", "start", "resume", "stop", "hold", "unhold", "abort", "clear", "status"}));
  plc->add_option("--host", host, "thermocell's PLC server address");
  plc->add_option("--port", port, "thermocell's PLC server port")->required()->check(CLI::Range(1, 65535));
  plc->add_option("--plan", plan, "plan number to select before the command")->check(CLI::Range(0, 65535));
  plc->add_flag("--door-open", no_door, "report the door open (interlock)");
  plc->add_flag("--safety-open", no_safety, "report the safety circuit open (interlock)");

  CLI::App* lamps = app.add_subcommand("lamps", "serve a simulated lamp controller until Ctrl-C");
  std::string map_file;
  lamps->add_option("--map", map_file, "lamp register map (config/lamps/*.yaml)")->required()->check(CLI::ExistingFile);
  lamps->add_option("--host", host, "address to listen on (loopback)");
  lamps->add_option("--port", port, "port to listen on; 0 picks one")->check(CLI::Range(0, 65535));
  std::string record;
  lamps->add_option("--record", record, "write the device's power as JSON lines to this file");

  CLI::App* robot = app.add_subcommand("robot", "play the cell's KRC (EKI peer and RSI client) until Ctrl-C");
  std::string cell_file;
  robot->add_option("--cell", cell_file, "cell configuration with a simulated robot")->required()->check(CLI::ExistingFile);

  CLI::App* grade = app.add_subcommand("grade", "grade a dry run's report.json against its scene's truth");
  std::string scene_file, report_file;
  bool json_lines = false;
  grade->add_option("--scene", scene_file, "the scene the dry run simulated")->required()->check(CLI::ExistingFile);
  grade->add_option("--report", report_file, "the job's report.json")->required()->check(CLI::ExistingFile);
  grade->add_flag("--json-lines", json_lines, "the headline figures as tools/bench JSON lines");

  CLI::App* pod =
      app.add_subcommand("pod", "the plan's model-assisted probability-of-detection study (MIL-HDBK-1823A)");
  std::string pod_cell, pod_plan, pod_out;
  int pod_inserts = 100, pod_threads = 2;
  std::uint64_t pod_seed = 1;
  std::vector<std::string> pod_jobs;
  std::string pod_standard;
  pod->add_option("--cell", pod_cell, "the cell, whose scene gives the error sources")->check(CLI::ExistingFile);
  pod->add_option("--plan", pod_plan, "the plan studied: a file, or a plan of the cell by number or name");
  pod->add_option("--from-jobs", pod_jobs, "measured instead: jobs on a reference standard (with --standard)")
      ->check(CLI::ExistingDirectory);
  pod->add_option("--standard", pod_standard, "the reference standard's certificate the jobs measured")
      ->check(CLI::ExistingFile);
  pod->add_option("--inserts", pod_inserts, "inserts per kind")->check(CLI::Range(1, 100000));
  pod->add_option("--seed", pod_seed, "the study's seed");
  pod->add_option("--threads", pod_threads, "panels reconstructed at once")->check(CLI::Range(1, 64));
  pod->add_option("--out", pod_out, "the study's folder")->required();

  CLI::App* compare =
      app.add_subcommand("pod-compare", "a dry run's a-hat against the POD study's fields made in memory");
  std::string compare_job, compare_cell;
  compare->add_option("--job", compare_job, "a dry run's job folder")->required()->check(CLI::ExistingDirectory);
  compare->add_option("--cell", compare_cell, "the cell the dry run ran, with its scene")
      ->required()
      ->check(CLI::ExistingFile);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : kBadInput;
  }
  if (plc->parsed()) return plc_command(action, host, port, plan, !no_door, !no_safety);
  if (robot->parsed()) return robot_command(cell_file);
  if (grade->parsed()) return grade_command(scene_file, report_file, json_lines);
  if (compare->parsed()) return pod_compare_command(compare_job, compare_cell);
  if (pod->parsed() && (!pod_jobs.empty() || !pod_standard.empty())) {
    if (pod_jobs.empty() || pod_standard.empty()) {
      std::cerr << "thermocell-sim pod: --from-jobs and --standard go together\n";
      return kBadInput;
    }
    return pod_from_jobs_command(pod_jobs, pod_standard, pod_out);
  }
  if (pod->parsed() && (pod_cell.empty() || pod_plan.empty())) {
    std::cerr << "thermocell-sim pod: a study needs --cell and --plan (or --from-jobs with --standard)\n";
    return kBadInput;
  }
  if (pod->parsed()) return pod_command(pod_cell, pod_plan, pod_inserts, pod_seed, pod_threads, pod_out);
  return lamps_command(map_file, host, port, record);
}
