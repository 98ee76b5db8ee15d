// thermocell-soak (tools/bench soak): demo jobs back to back in one thermocelld,
// with seeded faults, each interrupted job resumed to the end. Prints one JSON
// line per job (outcome, RSS, descriptors, threads, status round-trip p99) and a
// last line with the growth after warm-up.
//
// The daemon runs a copy of the cell file on ports of its own (+1000). The
// simulated camera keeps GigE Vision's fixed port 3956 on 127.0.0.1 (Aravis' fake
// camera serves an interface's address only), so no demo or e2e test may run
// beside a soak. The first job runs clean: its defects are the reference every
// later job must reproduce.
#include <CLI/CLI.hpp>
#include <yaml-cpp/yaml.h>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <mutex>
#include <optional>
#include <random>
#include <sstream>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "config/load.hpp"
#include "sim/truth/grader.hpp"
#include "tools/operator_client.hpp"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace std::chrono_literals;
using thermocell::tools::OperatorConnection;

// The device faults a job may meet (thermocellctl simulate): each one aborts the
// job, and the job resumes once it is cleared.
const std::vector<std::string> kFaults = {"lamps_drop",    "lamps_garbage", "projector_drop", "projector_garbage",
                                          "robot_drop",    "robot_estop",   "camera_freeze",  "lamps_silent"};

struct Options {
  int jobs = 20;
  unsigned seed = 1;
  int kill_every = 8;  // a kill -9 and restart in every kill_every-th job
  fs::path cell;
  fs::path daemon;
  fs::path work;
  double vertex_spacing_mm = 0;  // the plans' part meshes at this spacing (0: as the plans say)
  double clock_scale = 0;        // the cell's simulated clock at this scale (0: as the cell says)
  bool clean = false;            // no faults, no kills: the same job again, for its spread
  std::string pose_method;       // the plans' pose method ("": as the plans say)
};

// ---- the daemon ----

class Daemon {
 public:
  Daemon(fs::path binary, fs::path cell, fs::path socket, fs::path log)
      : binary_(std::move(binary)), cell_(std::move(cell)), socket_(std::move(socket)), log_(std::move(log)) {}
  ~Daemon() { kill(SIGTERM); }

  void start() {
    pid_ = ::fork();
    if (pid_ < 0) throw std::runtime_error("fork failed");
    if (pid_ == 0) {
      const int out = ::open(log_.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      ::dup2(out, 1);
      ::dup2(out, 2);
      ::execl(binary_.c_str(), binary_.c_str(), "--config", cell_.c_str(), "--socket", socket_.c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
    const auto end = std::chrono::steady_clock::now() + 30s;
    while (std::chrono::steady_clock::now() < end) {
      if (answers()) return;
      int status = 0;
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        throw std::runtime_error("thermocelld " +
                                 (WIFEXITED(status) ? "exited with " + std::to_string(WEXITSTATUS(status))
                                                    : "was killed by signal " + std::to_string(WTERMSIG(status))) +
                                 " at start; see " + log_.string());
      }
      std::this_thread::sleep_for(100ms);
    }
    throw std::runtime_error("thermocelld did not answer within 30 s; see " + log_.string());
  }
  void kill(int signal) {
    if (pid_ <= 0) return;
    ::kill(pid_, signal);
    int status = 0;
    ::waitpid(pid_, &status, 0);
    pid_ = -1;
  }
  pid_t pid() const { return pid_; }
  json ask(const json& request) { return OperatorConnection(socket_.string()).ask(request); }
  json status() { return ask({{"command", "status"}})["status"]; }
  std::string state() { return status()["state"].get<std::string>(); }
  bool answers() {
    try {
      return ask({{"command", "status"}}).value("ok", false);
    } catch (const std::exception&) {
      return false;
    }
  }
  bool reach(const std::string& wanted, std::chrono::seconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      if (state() == wanted) return true;
      std::this_thread::sleep_for(100ms);
    }
    return false;
  }
  const fs::path& socket() const { return socket_; }

 private:
  fs::path binary_, cell_, socket_, log_;
  pid_t pid_ = -1;
};

// What /proc says of the daemon process.
struct ProcessFigures {
  double rss_mb = 0;
  int threads = 0;
  int descriptors = 0;
};

ProcessFigures process_figures(pid_t pid) {
  ProcessFigures f;
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(status, line);) {
    std::istringstream in(line);
    std::string key;
    double value = 0;
    in >> key >> value;
    if (key == "VmRSS:") f.rss_mb = value / 1024;
    if (key == "Threads:") f.threads = static_cast<int>(value);
  }
  std::error_code ec;
  for (const auto& e : fs::directory_iterator("/proc/" + std::to_string(pid) + "/fd", ec)) {
    (void)e;
    ++f.descriptors;
  }
  return f;
}

// Asks `status` every 50 ms on a thread of its own and keeps the round trips: the
// event loop's latency as the operator sees it.
class StatusPinger {
 public:
  explicit StatusPinger(fs::path socket) : socket_(std::move(socket)), thread_([this] { run(); }) {}
  ~StatusPinger() {
    stop_ = true;
    thread_.join();
  }
  struct Figures {
    double p99_ms = NAN, max_ms = NAN;
    int failed = 0;  // requests without an answer (a restart in progress)
  };
  // The round trips since the last call.
  Figures take() {
    const std::lock_guard lock(mutex_);
    std::vector<double> t;
    t.swap(times_ms_);
    Figures f;
    f.failed = std::exchange(failed_, 0);
    if (t.empty()) return f;
    std::sort(t.begin(), t.end());
    f.p99_ms = t[std::min(t.size() - 1, static_cast<std::size_t>(std::ceil(0.99 * static_cast<double>(t.size()))) - 1)];
    f.max_ms = t.back();
    return f;
  }

 private:
  void run() {
    while (!stop_) {
      const auto begin = std::chrono::steady_clock::now();
      bool ok = false;
      try {
        ok = OperatorConnection(socket_.string()).ask({{"command", "status"}}).value("ok", false);
      } catch (const std::exception&) {
      }
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - begin).count();
      {
        const std::lock_guard lock(mutex_);
        if (ok) {
          times_ms_.push_back(ms);
        } else {
          ++failed_;  // a restart in progress, counted apart
        }
      }
      std::this_thread::sleep_for(50ms);
    }
  }
  fs::path socket_;
  std::atomic<bool> stop_{false};
  std::mutex mutex_;
  std::vector<double> times_ms_;
  int failed_ = 0;
  std::thread thread_;
};

// ---- the cell copy ----

// The cell file with its paths made absolute (they were relative to its folder),
// ports moved by +1000 and the jobs in `work`. With `vertex_spacing_mm`, each plan
// is copied into `work` with its part meshed at that spacing: the demo panel at
// 0.56 mm has the 1.6 M vertices of the thesis' fuselage panel (ARCHITECTURE.md).
// With `pose_method`, each plan is copied with that pose method.
fs::path write_cell(const fs::path& cell, const fs::path& work, double vertex_spacing_mm, double clock_scale,
                    const std::string& pose_method) {
  YAML::Node root = YAML::LoadFile(cell.string());
  const fs::path dir = fs::absolute(cell).parent_path();
  const auto absolute = [&](YAML::Node node) {
    if (node && node.IsScalar()) node = (dir / node.as<std::string>()).lexically_normal().string();
  };
  YAML::Node devices = root["devices"];
  devices["robot"]["eki"]["port"] = devices["robot"]["eki"]["port"].as<int>() + 1000;
  devices["robot"]["rsi"]["port"] = devices["robot"]["rsi"]["port"].as<int>() + 1000;
  for (const char* d : {"lamps", "plc"}) devices[d]["port"] = devices[d]["port"].as<int>() + 1000;
  absolute(devices["lamps"]["register_map"]);
  for (YAML::Node projector : devices["projectors"]) {
    projector["port"] = projector["port"].as<int>() + 1000;
    absolute(projector["dialect"]);
  }
  absolute(root["calibration"]["intrinsics"]);
  absolute(root["calibration"]["hand_eye"]);
  absolute(root["simulation"]["scene"]);
  for (YAML::Node plan : root["plans"]) {
    absolute(plan["file"]);
    if (vertex_spacing_mm <= 0 && pose_method.empty()) continue;
    YAML::Node plan_file = YAML::LoadFile(plan["file"].as<std::string>());
    if (vertex_spacing_mm > 0) plan_file["part"]["surface"]["vertex_spacing_mm"] = vertex_spacing_mm;
    if (!pose_method.empty()) plan_file["pose_method"] = pose_method;
    const fs::path copy = work / ("plan-" + plan["number"].as<std::string>() + ".yaml");
    std::ofstream(copy) << YAML::Dump(plan_file) << "\n";
    plan["file"] = copy.string();
  }
  if (clock_scale > 0) root["clock"]["scale"] = clock_scale;
  root["storage"]["jobs_root"] = (work / "jobs").string();
  root["name"] = root["name"].as<std::string>() + "-soak";
  const fs::path out = work / "cell.yaml";
  std::ofstream(out) << YAML::Dump(root) << "\n";
  return out;
}

// ---- one job ----

struct JobResult {
  std::string id;
  std::string scenario = "clean";
  std::string outcome;
  int resumes = 0;
  double wall_s = 0;
  json report;
  json vertices;     // the model's, from the report
  json model_build_s;
};

json must(Daemon& d, const json& request) {
  const json answer = d.ask(request);
  if (!answer.value("ok", false)) throw std::runtime_error(request.dump() + " refused: " + answer.dump());
  return answer;
}

void reset_to_idle(Daemon& d) {
  const auto end = std::chrono::steady_clock::now() + 60s;
  // Interlocks close a moment after start; an unconfirmed off holds Reset.
  while (std::chrono::steady_clock::now() < end) {
    const json s = d.status();
    if (s["state"] == "Idle") return;
    if (s["state"] == "Aborted") d.ask({{"command", "clear"}});
    if (s["state"] == "Complete") d.ask({{"command", "reset"}});
    if (s["state"] == "Stopped" && !s.contains("alarms") && s["interlocks"]["door_closed"] == true) d.ask({{"command", "reset"}});
    std::this_thread::sleep_for(200ms);
  }
  throw std::runtime_error("the cell did not reach Idle within 60 s: " + d.status().dump());
}

// Waits until `fields_done` reaches `field` (or the job ends).
void wait_fields(Daemon& d, int field) {
  const auto end = std::chrono::steady_clock::now() + 600s;
  while (std::chrono::steady_clock::now() < end) {
    const json s = d.status();
    if (s["fields_done"].get<int>() >= field || s["state"] != "Execute") return;
    std::this_thread::sleep_for(100ms);
  }
}

JobResult run_job(Daemon& d, int index, std::mt19937& rng, const Options& o) {
  JobResult r;
  const auto begin = std::chrono::steady_clock::now();
  reset_to_idle(d);
  r.id = must(d, {{"command", "start"}, {"plan", "1"}})["job"].get<std::string>();
  const int fields = d.status()["fields_total"].get<int>();
  std::uniform_int_distribution<int> at(1, std::max(1, fields - 2));
  const bool kill = !o.clean && o.kill_every > 0 && index % o.kill_every == o.kill_every - 1;
  const bool fault = !o.clean && index > 0 && !kill && std::bernoulli_distribution(0.6)(rng);
  if (kill) {
    r.scenario = "kill -9 and restart";
    wait_fields(d, at(rng));
    d.kill(SIGKILL);
    d.start();
  } else if (fault) {
    r.scenario = kFaults[std::uniform_int_distribution<std::size_t>(0, kFaults.size() - 1)(rng)];
    wait_fields(d, at(rng));
    must(d, {{"command", "simulate"}, {"fault", r.scenario}, {"on", true}});
    const auto end = std::chrono::steady_clock::now() + 120s;
    while (d.state() != "Aborted" && d.state() != "Complete" && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(100ms);
    must(d, {{"command", "simulate"}, {"fault", r.scenario}, {"on", false}});
  }
  for (;;) {
    const auto end = std::chrono::steady_clock::now() + 900s;
    std::string state;
    while ((state = d.state()) != "Complete" && state != "Aborted" && state != "Stopped" &&
           std::chrono::steady_clock::now() < end) {
      std::this_thread::sleep_for(200ms);
    }
    if (state == "Complete") break;
    if (r.resumes == 3) {
      r.outcome = "failed: still " + state + " after 3 resumes (" + d.status()["stop_reason"].get<std::string>() + ")";
      return r;
    }
    reset_to_idle(d);
    must(d, {{"command", "resume"}, {"job", r.id}});
    ++r.resumes;
  }
  const json job = must(d, {{"command", "job"}, {"job", r.id}});
  r.report = job["report"];
  r.vertices = job["report"].value("coverage", json::object()).value("vertices", json(nullptr));
  r.model_build_s = job["report"].value("timings", json::object()).value("model_build_s", json(nullptr));
  r.outcome = r.resumes == 0 ? "complete" : "complete after " + std::to_string(r.resumes) + " resume(s)";
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
  return r;
}

// A job's defects against the scene's truth (sim/truth/grader.hpp) and against
// the first job's. A job has the same defects as the clean first one when the
// grader matches the same planted defects, each within the bound (with PnP poses
// kLocalisationBoundMm, the end-to-end tests' bound; with the robot's, the scene's
// robot error bound), and finds nothing else. The truth is the reference,
// not the first job's centroids: two runs within 0.6 mm of it each may lie 1.2 mm
// apart, which says nothing against either; that distance is printed as a figure.
constexpr double kLocalisationBoundMm = 1.0;

// What the grader says of one job's report.
struct Graded {
  json planted_found = json::array();  // planted ids matched (not as fragments), sorted
  double localisation_max_mm = 0;
  std::size_t false_positives = 0;
  int robot_fields = 0;               // fields whose pose came from the robot
  int robot_fields_within_bound = 0;  // of those, within the scene's robot error bound
};

Graded graded(const thermocell::config::SceneConfig& scene, const json& report) {
  const json grade = thermocell::sim::grade_report(scene, report);
  Graded g;
  std::vector<std::string> ids;
  for (const json& m : grade["matches"]) {
    if (m.value("fragment", false)) continue;
    ids.push_back(m["planted"].get<std::string>());
    g.localisation_max_mm = std::max(g.localisation_max_mm, m["localisation_error_mm"].get<double>());
  }
  std::sort(ids.begin(), ids.end());
  g.planted_found = ids;
  g.false_positives = grade["false_positives"].size();
  g.robot_fields = grade["robot_error"]["robot_method_fields"].get<int>();
  g.robot_fields_within_bound = grade["robot_error"]["robot_method_within_bound"].get<int>();
  return g;
}

struct DefectComparison {
  Graded grade;
  std::string why;                 // empty: the same defects
  double shift_from_first_mm = 0;  // largest distance of a defect to the nearest of the first job's
};

DefectComparison compare_defects(const thermocell::config::SceneConfig& scene, const json& report, const json& first_report,
                                 const Graded& first, double bound_mm) {
  DefectComparison c;
  c.grade = graded(scene, report);
  const json& defects = report["defects"];
  for (const json& d : defects) {
    double nearest = std::numeric_limits<double>::infinity();
    for (const json& f : first_report["defects"]) {
      double squared = 0;
      for (std::size_t k = 0; k < 3; ++k) squared += std::pow(d["centroid_mm"][k].get<double>() - f["centroid_mm"][k].get<double>(), 2);
      nearest = std::min(nearest, std::sqrt(squared));
    }
    c.shift_from_first_mm = std::max(c.shift_from_first_mm, nearest);
  }
  if (c.grade.false_positives > 0) {
    c.why = std::to_string(c.grade.false_positives) + " false positive(s)";
  } else if (c.grade.planted_found != first.planted_found) {
    c.why = "found planted " + c.grade.planted_found.dump() + ", the first job " + first.planted_found.dump();
  } else if (c.grade.localisation_max_mm > bound_mm) {
    c.why = "a defect " + std::to_string(c.grade.localisation_max_mm) + " mm from its planted centre";
  } else if (defects.size() != first_report["defects"].size()) {
    c.why = std::to_string(defects.size()) + " defects, the first job " + std::to_string(first_report["defects"].size());
  }
  return c;
}

double growth_pct(double warm, double last) { return warm > 0 ? 100 * (last - warm) / warm : 0; }

// A figure in ms to 0.1 ms, or null when nothing was measured.
json figure(double ms) { return std::isfinite(ms) ? json(std::round(ms * 10) / 10) : json(nullptr); }

// The daemon process's figures after one job.
struct Sample {
  ProcessFigures process;
  pid_t pid;
};

// Growth after warm-up, within the daemon process that served the most jobs (a
// restart starts a fresh process): from its third job to its last.
void add_growth(const std::vector<Sample>& samples, json& summary) {
  std::size_t best_begin = 0, best_length = 0;
  for (std::size_t b = 0; b < samples.size();) {
    std::size_t e = b;
    while (e < samples.size() && samples[e].pid == samples[b].pid) ++e;
    if (e - b > best_length) best_begin = b, best_length = e - b;
    b = e;
  }
  summary["longest_process_jobs"] = best_length;
  if (best_length < 4) return;
  const ProcessFigures& warm = samples[best_begin + 2].process;
  const ProcessFigures& last = samples[best_begin + best_length - 1].process;
  summary["rss_growth_pct"] = std::round(growth_pct(warm.rss_mb, last.rss_mb) * 100) / 100;
  summary["descriptor_growth_pct"] = std::round(growth_pct(warm.descriptors, last.descriptors) * 100) / 100;
  summary["thread_growth_pct"] = std::round(growth_pct(warm.threads, last.threads) * 100) / 100;
}

// One job's line of figures.
json job_line(int i, const JobResult& r, double scale, const DefectComparison& defects, bool same, const ProcessFigures& p,
              const StatusPinger::Figures& round_trip) {
  return json{{"bench", "soak"},
              {"job", i + 1},
              {"id", r.id},
              {"scenario", r.scenario},
              {"outcome", r.outcome},
              {"wall_s", std::round(r.wall_s * 10) / 10},
              {"clock_scale", scale},
              {"simulated_s", std::round(r.wall_s * scale)},
              {"defects", r.report.contains("defects") ? r.report["defects"].size() : 0},
              {"planted_found", defects.grade.planted_found},
              {"localisation_max_mm", std::round(defects.grade.localisation_max_mm * 100) / 100},
              {"shift_from_job_1_mm", std::round(defects.shift_from_first_mm * 100) / 100},
              {"same_defects_as_job_1", same},
              {"defects_differ", defects.why.empty() ? json(nullptr) : json(defects.why)},
              {"robot_method_fields", defects.grade.robot_fields},
              {"robot_method_fields_within_bound", defects.grade.robot_fields_within_bound},
              {"vertices", r.vertices},
              {"model_build_s", r.model_build_s},
              {"rss_mb", std::round(p.rss_mb * 10) / 10},
              {"descriptors", p.descriptors},
              {"threads", p.threads},
              {"status_p99_ms", figure(round_trip.p99_ms)},
              {"status_max_ms", figure(round_trip.max_ms)},
              {"status_failed", round_trip.failed}};
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  o.cell = fs::path(THERMOCELL_SOURCE_DIR) / "config/cells/demo.yaml";
  o.daemon = THERMOCELL_DAEMON_BINARY;
  o.work = fs::path(THERMOCELL_SOURCE_DIR) / "var/soak";
  CLI::App app{"thermocell-soak: demo jobs back to back in one thermocelld, with seeded faults"};
  app.add_option("--jobs", o.jobs, "jobs to run")->check(CLI::Range(1, 10000));
  app.add_option("--seed", o.seed, "seed of the fault schedule");
  app.add_option("--kill-every", o.kill_every, "a kill -9 and restart in every Nth job (0: never)")->check(CLI::Range(0, 10000));
  app.add_option("--cell", o.cell, "the cell file (its ports are moved by +1000)")->check(CLI::ExistingFile);
  app.add_option("--daemon", o.daemon, "the thermocelld binary")->check(CLI::ExistingFile);
  app.add_option("--work", o.work, "folder for the cell copy, the jobs and the log (emptied first)");
  app.add_option("--clock-scale", o.clock_scale, "run the cell's simulated clock this many times faster than real time")
      ->check(CLI::Range(1.0, 1000.0));
  app.add_flag("--clean", o.clean,
               "no faults and no kills: every job the same clean run, so that the shift from job 1 is the run-to-run spread");
  app.add_option("--pose-method", o.pose_method, "run the plans with this pose method; a defect then counts as found "
                                                "within the scene's robot error bound, not 1 mm")
      ->check(CLI::IsMember({"pnp", "robot", "hybrid"}));
  app.add_option("--vertex-spacing", o.vertex_spacing_mm, "mesh the plans' parts at this spacing, mm (0.56: 1.6 M vertices)")
      ->check(CLI::Range(0.1, 100.0));
  CLI11_PARSE(app, argc, argv);

  try {
    fs::remove_all(o.work);
    fs::create_directories(o.work);
    const fs::path cell_file = write_cell(o.cell, o.work, o.vertex_spacing_mm, o.clock_scale, o.pose_method);
    const thermocell::config::CellConfig cell = thermocell::config::load_cell(cell_file);
    if (!cell.scene) throw std::runtime_error(cell_file.string() + " simulates no scene: the soak grades against one");
    const double scale = cell.clock.scale;
    // The robot's own error, not the PnP bound, where the robot gives the poses.
    const double bound_mm = o.pose_method == "robot" ? thermocell::sim::robot_error_bound_mm(cell.scene->robot_error)
                                                      : kLocalisationBoundMm;
    Daemon daemon(o.daemon, cell_file, o.work / "thermocelld.sock", o.work / "thermocelld.log");
    daemon.start();
    std::mt19937 rng(o.seed);
    StatusPinger pinger(daemon.socket());
    json reference;
    Graded reference_grade;  // graded once, when job 1 ends
    std::vector<Sample> samples;
    int failures = 0, mismatches = 0;
    double worst_p99 = 0, worst_max = 0, largest_shift = 0, largest_localisation = 0;
    for (int i = 0; i < o.jobs; ++i) {
      JobResult r;
      try {
        r = run_job(daemon, i, rng, o);
      } catch (const std::exception& e) {
        r.outcome = std::string("failed: ") + e.what();
      }
      const StatusPinger::Figures round_trip = pinger.take();
      const ProcessFigures p = process_figures(daemon.pid());
      samples.push_back({p, daemon.pid()});
      const bool complete = r.outcome.rfind("complete", 0) == 0;
      DefectComparison defects;
      try {
        if (i == 0 && complete) {
          reference = r.report;
          reference_grade = graded(*cell.scene, reference);
        }
        if (complete && reference.is_object()) {
          defects = compare_defects(*cell.scene, r.report, reference, reference_grade, bound_mm);
        }
      } catch (const std::exception& e) {
        defects.why = std::string("the report cannot be graded: ") + e.what();
      }
      const bool same = complete && reference.is_object() && defects.why.empty();
      largest_shift = std::max(largest_shift, defects.shift_from_first_mm);
      largest_localisation = std::max(largest_localisation, defects.grade.localisation_max_mm);
      failures += complete ? 0 : 1;
      mismatches += same ? 0 : 1;
      if (std::isfinite(round_trip.p99_ms)) worst_p99 = std::max(worst_p99, round_trip.p99_ms);
      if (std::isfinite(round_trip.max_ms)) worst_max = std::max(worst_max, round_trip.max_ms);
      std::cout << job_line(i, r, scale, defects, same, p, round_trip).dump() << std::endl;
    }
    json summary = {{"bench", "soak"}, {"jobs", o.jobs}, {"seed", o.seed}, {"failed_jobs", failures},
                    {"jobs_with_other_defects", mismatches}, {"worst_status_p99_ms", std::round(worst_p99 * 10) / 10},
                    {"worst_status_max_ms", std::round(worst_max * 10) / 10},
                    {"largest_shift_from_job_1_mm", std::round(largest_shift * 100) / 100},
                    {"largest_localisation_mm", std::round(largest_localisation * 100) / 100},
                    {"clean", o.clean}, {"vertex_spacing_mm", o.vertex_spacing_mm},
                    {"pose_method", o.pose_method.empty() ? json("as planned") : json(o.pose_method)},
                    {"localisation_bound_mm", bound_mm}};
    add_growth(samples, summary);
    std::cout << summary.dump() << std::endl;
    daemon.kill(SIGTERM);
    return failures == 0 && mismatches == 0 ? 0 : 1;
  } catch (const std::exception& e) {
    std::cerr << "thermocell-soak: " << e.what() << "\n";
    return 2;
  }
}
