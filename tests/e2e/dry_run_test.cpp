// thermocelld end to end on loopback: a small cell (two fields over a flat plate
// with two planted defects, two lock-in frequencies) with every device simulated.
// A complete run finds the defects where they are, with each pose method; each
// simulated device failing (dropping, silent, garbage, E-stop, freeze,
// over-temperature, heartbeat loss) in each phase it is used in, the move
// included, ends in Aborted with its reason and the lamps off, and the job
// resumes to the same result; kill -9 mid-field leaves a job that the PLC resumes
// without touching the field already complete.
#include <boost/asio/local/stream_protocol.hpp>
#include <boost/asio/read_until.hpp>
#include <boost/asio/streambuf.hpp>
#include <boost/asio/write.hpp>
#include <catch2/catch.hpp>
#include <modbus/modbus.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

#include "config/load.hpp"
#include "config/standard.hpp"
#include "controller/verification.hpp"
#include "reconstruction/camera/camera.hpp"
#include "reconstruction/mesh/mesh_io.hpp"
#include "sim/pod/pod_study.hpp"
#include "sim/scene/thermal_scene.hpp"
#include "tests/support/chromium.hpp"
#include "tests/support/eventually.hpp"
#include "tests/support/field_render.hpp"
#include "tests/support/hostile_peer.hpp"
#include "tests/support/mqtt_broker.hpp"
#include "tests/support/run_command.hpp"
#include "tests/support/small_filesystem.hpp"
#include "tests/support/temp_dir.hpp"

using nlohmann::json;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

std::string config(const std::string& name) { return (thermocell::test::source_dir() / "config" / name).string(); }

// The daemon's clock runs this many times real time. A sanitizer build renders and
// decodes several times slower, and on CI's two cores, loaded, it lost frames of a
// 4 Hz stream at 40x (160 frames a second) and stalled the loop past the lamps'
// 5 s watchdog (125 ms of real time): half the pace there.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
constexpr int kClockScale = 20;
#else
constexpr int kClockScale = 40;
#endif
const std::string kScaledClock = "clock:\n  kind: scaled\n  scale: " + std::to_string(kClockScale) + "\n";

// Two fields 100 mm apart over a 320 x 200 mm plate, the camera 550 mm above
// each centre, nine laser points on a 3 x 3 grid around it. A 0.4 Hz run and a
// 0.1 Hz run: two layers, and a lock-in phase long enough for a PLC heartbeat to
// go stale in. Each transient lasts 500 ms of real time at 40x. The demodulator
// is attached once the lamps' start is confirmed, and frames of the window that
// arrive before that are not used: with 250 ms, a loop held up for longer (CI's
// two cores, 2026-12-22) voided records, and a field measured again moved the
// robot a fault-matrix case had silenced for the move after it.
// Two projectors 2 m above the plate, one over each half: with an 11.5 degree
// field each reaches 200 mm round the point below it, so the left one reaches
// defect A (x = -60) and not B (x = 70), the right one B and not A.
struct TestProjector {
  const char* name;
  int port;
  Eigen::Vector3d position_mm;
};
const std::array<TestProjector, 2> kProjectors{{{"left", 15122, {-150, 0, 2000}}, {"right", 15123, {150, 0, 2000}}}};

std::string projectors_yaml() {
  std::ostringstream s;
  s << "  projectors:\n";
  for (const TestProjector& p : kProjectors) {
    s << "    - {name: " << p.name << ", mode: simulated, host: 127.0.0.1, port: " << p.port
      << ", timeout_ms: 5000, dialect: " << config("projectors/lap-default.yaml") << ",\n"
      << "       position_mm: [" << p.position_mm.x() << ", 0, " << p.position_mm.z() << "], aim_mm: ["
      << p.position_mm.x() << ", 0, 0], field_of_view_deg: 11.5}\n";
  }
  return s.str();
}

std::string plan_yaml(const std::string& pose_method) {
  std::ostringstream s;
  s << "format: thermocell-plan-v1\nname: e2e-plate-" << pose_method << "\n"
    << "part:\n  surface: {kind: flat_plate, length_mm: 320, width_mm: 200, vertex_spacing_mm: 2}\n"
    << "material: {name: CFRP, diffusivity_mm2_s: 0.4}\n"
    << "robot: {base: 1, tool: 0, motion: ptp, speed_pct: 30}\n"
    << "pose_method: " << pose_method << "\nfield_order: as_planned\nexcitation: {offset_pct: 50, amplitude_pct: 40}\n"
    << "lockin:\n  - {frequency_hz: 0.4, transient_periods: 8, measurement_periods: 3, frame_rate_hz: 4}\n"
    << "  - {frequency_hz: 0.1, transient_periods: 2, measurement_periods: 2, frame_rate_hz: 1}\n"
    << "frames_per_reference_point: 4\noverlays: [welds.csv]\nfields:\n";
  int id = 1;
  for (const double x : {-50.0, 50.0}) {
    s << "  - id: " << id++ << "\n    base_from_cam: [" << x << ", 0, 550, 0, 0, 180]\n    reference_points_mm:\n";
    std::string projectors;
    for (const double dy : {-45.0, 0.0, 45.0}) {
      for (const double dx : {-60.0, 0.0, 60.0}) {
        s << "      - [" << x + dx << ", " << dy << ", 0]\n";
        // Each field's points shared between the two projectors (kProjectors), by side.
        projectors += std::string(projectors.empty() ? "" : ", ") + (x + dx < 0 ? "left" : "right");
      }
    }
    s << "    reference_projectors: [" << projectors << "]\n";
  }
  return s.str();
}

std::string scene_yaml() {
  return "format: thermocell-scene-v1\nname: e2e-plate\nseed: 7\n"
         "part:\n  surface: {kind: flat_plate, length_mm: 320, width_mm: 200, vertex_spacing_mm: 2}\n"
         "material: {name: CFRP, diffusivity_mm2_s: 0.4, conductivity_w_mk: 0.6, thickness_mm: 4, emissivity: 0.92,"
         " in_plane_anisotropy: 4, fibre_direction: [1, 0, 0]}\n"
         "defects:\n"
         "  - {id: A, shape: circle, size_mm: 18, center_mm: [-60, 20, 0], depth_mm: 0.3, kind: air_gap}\n"
         "  - {id: B, shape: square, size_mm: 18, center_mm: [70, -25, 0], depth_mm: 0.4, kind: air_gap}\n"
         "camera:\n  intrinsics: " + config("calibration/thesis-camera.yaml") +
         "\n  calibration_error: [0.3, -0.2, 0.4, 0.02, -0.01, 0.015]\n  netd_mk: 22\n  bits: 14\n"
         "  counts_per_kelvin: 100\n  ambient_k: 295.15\n  bad_pixels: 12\n"
         "lamps:\n  irradiance_w_m2: 1500\n  time_constant_s: 0.3\n";
}

// The plant's MQTT broker: started by the tests that read what the daemon publishes;
// the others run with it down, which the daemon must not notice.
constexpr int kPlantBrokerPort = 15124;
// The live page of every e2e daemon: the fault matrices run with it serving.
constexpr int kWebPort = 15125;

// The demo cell's devices on other ports (a demo may run beside the tests), the
// jobs in the test's folder.
std::string cell_yaml(const fs::path& dir) {
  return "format: thermocell-cell-v1\nname: e2e-cell\ndevices:\n"
         "  robot:\n    mode: simulated\n    eki: {role: client, host: 127.0.0.1, port: 54700}\n"
         "    rsi: {host: 127.0.0.1, port: 49252, cycle_ms: 4, sensor_type: ImFree}\n"
         "  lamps:\n    mode: simulated\n    host: 127.0.0.1\n    port: 15120\n    profile: generator\n"
         "    register_map: " + config("lamps/sine-generator.yaml") +
         "\n    response_timeout_ms: 2500\n    watchdog_ms: 5000\n"
         + projectors_yaml() +
         "  camera:\n    mode: simulated\n    device: 127.0.0.1\n    packet_size_bytes: 8000\n"
         "  plc:\n    mode: simulated\n    host: 127.0.0.1\n    port: 15121\n    allowed_clients: [127.0.0.1]\n"
         "    heartbeat_timeout_ms: 300\n"
         "calibration:\n  intrinsics: " + config("calibration/thesis-camera.yaml") +
         "\n  hand_eye: " + config("calibration/thesis-hand-eye.yaml") +
         "\nstorage:\n  jobs_root: " + (dir / "jobs").string() +
         // Printing a PDF per job would slow the fault matrices' many jobs: on only where checked.
         "\n  report_pdf: false" +
         "\nlogging:\n  level: info\nrealtime:\n  policy: off\n" + kScaledClock +
         "plant:\n  mqtt: {host: 127.0.0.1, port: " + std::to_string(kPlantBrokerPort) + ", keepalive_s: 5}\n"
         "web:\n  listen: 127.0.0.1:" + std::to_string(kWebPort) + "\n"
         "plans:\n  - {number: 1, file: " + (dir / "plan-pnp.yaml").string() + "}\n"
         "  - {number: 2, file: " + (dir / "plan-robot.yaml").string() + "}\n"
         "  - {number: 3, file: " + (dir / "plan-hybrid.yaml").string() + "}\n"
         "simulation:\n  scene: " + (dir / "scene.yaml").string() + "\n";
}

void replace_once(std::string& text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  REQUIRE(at != std::string::npos);
  text.replace(at, from.size(), to);
}

// The lamp controller as a device of its own (thermocell-sim lamps in another
// process, the setpoint profile, on port 15130), so that what the lamps do when the
// daemon dies is seen. Its record file is the device's view: a Modbus read from the
// test would itself feed the device's watchdog.
class ExternalLamps {
 public:
  static constexpr int kPort = 15130;
  explicit ExternalLamps(const thermocell::test::TempDir& dir) : record_(dir.path() / "lamps.jsonl") {
    pid_ = ::fork();
    REQUIRE(pid_ >= 0);
    if (pid_ == 0) {
      const std::string map = config("lamps/thyristor-setpoint.yaml");
      const std::string port = std::to_string(kPort);
      ::execl(THERMOCELL_SIM_BINARY, THERMOCELL_SIM_BINARY, "lamps", "--map", map.c_str(), "--port", port.c_str(),
              "--record", record_.c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
    REQUIRE(thermocell::test::eventually([&] { return !last().is_null(); }, 5000ms));
  }
  ~ExternalLamps() {
    ::kill(pid_, SIGTERM);
    ::waitpid(pid_, nullptr, 0);
  }
  // The device's latest record line: commanded_pct (its setpoint), radiated_pct, watchdog_trips, t_ms.
  json last() const { return lines().empty() ? json() : lines().back(); }
  std::vector<json> lines() const {
    std::ifstream in(record_);
    std::vector<json> out;
    for (std::string line; std::getline(in, line);) {
      if (!line.empty() && line.back() == '}') out.push_back(json::parse(line));
    }
    return out;
  }
  // As a daemon killed mid-run leaves them: the setpoint at `pct`, no watchdog armed.
  void leave_on(double pct) {
    modbus_t* ctx = modbus_new_tcp("127.0.0.1", kPort);
    REQUIRE(ctx != nullptr);
    REQUIRE(modbus_connect(ctx) == 0);
    const auto counts = static_cast<std::uint16_t>(pct / 100 * 4096);  // thyristor-setpoint.yaml: 4096 = 100 %
    CHECK(modbus_write_register(ctx, 0, counts) == 1);
    modbus_close(ctx);
    modbus_free(ctx);
  }

 private:
  fs::path record_;
  pid_t pid_ = -1;
};

struct DaemonOptions {
  std::string scene_extra;      // more keys of the scene file (robot simulation faults)
  bool external_lamps = false;  // the lamps are ExternalLamps, the clock real time
  std::vector<std::pair<std::string, std::string>> cell_edits;  // text replaced in the cell file
};

class Daemon {
 public:
  explicit Daemon(const thermocell::test::TempDir& dir, const std::string& scene_extra = "")
      : Daemon(dir, DaemonOptions{scene_extra, false, {}}) {}
  Daemon(const thermocell::test::TempDir& dir, const DaemonOptions& options)
      : socket_((dir.path() / "ctl.sock").string()) {
    for (const char* method : {"pnp", "robot", "hybrid"}) dir.write(std::string("plan-") + method + ".yaml", plan_yaml(method));
    dir.write("welds.csv", "kind,name,x,y,z\npoint,weld 1,-60,20,0\nline,stringer,-150,60,0\nline,stringer,150,60,0\n");
    scene_ = dir.write("scene.yaml", scene_yaml() + options.scene_extra);
    std::string cell = cell_yaml(dir.path());
    if (options.external_lamps) {
      // A device outside the daemon: hardware mode, so the clock must be real time,
      // and the defaults of a real cell (200 ms replies, 1 s watchdog).
      replace_once(cell, "  lamps:\n    mode: simulated\n    host: 127.0.0.1\n    port: 15120\n    profile: generator\n",
                   "  lamps:\n    mode: hardware\n    host: 127.0.0.1\n    port: " + std::to_string(ExternalLamps::kPort) +
                       "\n    profile: setpoint\n");
      replace_once(cell, "lamps/sine-generator.yaml", "lamps/thyristor-setpoint.yaml");
      replace_once(cell, "\n    response_timeout_ms: 2500\n    watchdog_ms: 5000\n", "\n");
      replace_once(cell, kScaledClock, "clock:\n  kind: steady\n");
    }
    for (const auto& [from, to] : options.cell_edits) replace_once(cell, from, to);
    cell_ = dir.write("cell.yaml", cell).string();
    log_ = (dir.path() / "thermocelld.log").string();
  }
  ~Daemon() { stop(SIGTERM); }

  void start() {
    pid_ = ::fork();
    REQUIRE(pid_ >= 0);
    if (pid_ == 0) {
      const int out = ::open(log_.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      ::dup2(out, 2);
      ::execl(THERMOCELL_DAEMON_BINARY, THERMOCELL_DAEMON_BINARY, "--config", cell_.c_str(), "--socket", socket_.c_str(),
              static_cast<char*>(nullptr));
      _exit(127);
    }
    REQUIRE(thermocell::test::eventually([&] { return connected(); }, 10000ms));
  }
  // Returns the exit status (or the signal).
  int stop(int signal) {
    if (pid_ <= 0) return -1;
    ::kill(pid_, signal);
    int status = 0;
    ::waitpid(pid_, &status, 0);
    pid_ = -1;
    return status;
  }

  json ask(const json& request) {
    boost::asio::io_context io;
    boost::asio::local::stream_protocol::socket s(io);
    s.connect(boost::asio::local::stream_protocol::endpoint(socket_));
    boost::asio::write(s, boost::asio::buffer(request.dump() + "\n"));
    boost::asio::streambuf in;
    boost::asio::read_until(s, in, '\n');
    std::istream lines(&in);
    std::string line;
    std::getline(lines, line);
    return json::parse(line);
  }
  json status() { return ask({{"command", "status"}})["status"]; }
  std::string state() { return status()["state"].get<std::string>(); }
  // On failure the daemon's last log lines go with the failed check's message.
  bool reach(const std::string& wanted, std::chrono::milliseconds timeout = 60000ms) {
    bool reached = false;
    try {
      reached = thermocell::test::eventually([&] { return state() == wanted; }, timeout);
    } catch (const std::exception& e) {
      UNSCOPED_INFO("the daemon stopped answering (" << e.what() << "); its log ends:\n" << log_tail());
      throw;
    }
    if (!reached) {
      std::string now;
      try {
        now = status().dump();
      } catch (const std::exception& e) {
        now = std::string("no answer (") + e.what() + ")";
      }
      UNSCOPED_INFO("never reached " << wanted << "; the daemon's status: " << now << "\nits log ends:\n" << log_tail());
    }
    return reached;
  }
  json job(const std::string& id) { return ask({{"command", "job"}, {"job", id}}); }
  const fs::path& scene_file() const { return scene_; }
  // The end of the daemon's log, for the message of a failed check.
  std::string log_tail() const {
    std::ifstream in(log_);
    const std::string text(std::istreambuf_iterator<char>(in), {});
    return text.size() > 4000 ? text.substr(text.size() - 4000) : text;
  }

 private:
  fs::path scene_;
  bool connected() {
    try {
      return ask({{"command", "status"}})["ok"] == true;
    } catch (const std::exception&) {
      return false;
    }
  }
  std::string socket_, cell_, log_;
  pid_t pid_ = -1;
};

// The simulated lamp controller's own setpoint and radiated power, not the driver's
// memory of what it commanded.
bool lamps_dark(Daemon& daemon) {
  const bool dark = thermocell::test::eventually(
      [&] {
        const json device = daemon.status()["simulation"]["lamps"];
        return device["setpoint_pct"].get<double>() == 0 && device["radiated_pct"].get<double>() < 0.5;
      },
      5000ms);
  if (!dark) UNSCOPED_INFO("the lamp simulator: " << daemon.status()["simulation"]["lamps"].dump());
  return dark;
}

// What Reset waits for, as a PLC program would: the simulated PLC closes the
// interlocks a moment after the daemon serves, and the lamps' off at start-up is
// confirmed by the device a moment after it connects (a loaded host: hundreds of
// ms). Reset is refused until both.
bool ready_for_reset(Daemon& d) {
  const json s = d.status();
  return s["interlocks"]["door_closed"] == true && s["interlocks"]["safety_circuit_ok"] == true && !s.contains("alarms");
}

void press_reset(Daemon& d) {
  REQUIRE(thermocell::test::eventually([&] { return ready_for_reset(d); }, 10000ms));
  const json answer = d.ask({{"command", "reset"}});
  INFO(answer.dump());
  REQUIRE(answer["ok"] == true);
}

// Reset, then Start `plan` (its number): the job's id.
std::string start_job(Daemon& d, const std::string& plan = "1") {
  press_reset(d);
  REQUIRE(d.reach("Idle", 20000ms));
  const json started = d.ask({{"command", "start"}, {"plan", plan}});
  INFO(started.dump());
  REQUIRE(started["ok"] == true);
  return started["job"].get<std::string>();
}

// A command from a second PLC client (thermocell-sim plc) to the cell's PLC
// server; the in-process PLC simulator keeps beating the heartbeat.
thermocell::test::CommandRun plc(const std::string& action, int plan = 0) {
  return thermocell::test::run_command(std::string(THERMOCELL_SIM_BINARY) + " plc " + action + " --port 15121" +
                                       (plan > 0 ? " --plan " + std::to_string(plan) : ""));
}

// The grade from outside the daemon: thermocell-sim grade reads the scene file and
// the job's report.json (sim/truth/grader.hpp), not what the daemon says of its truth.
json grade(const fs::path& scene, const json& job) {
  const fs::path report = fs::path(job["dir"].get<std::string>()) / "report.json";
  const auto run = thermocell::test::run_command(std::string(THERMOCELL_SIM_BINARY) + " grade --scene '" + scene.string() +
                                                 "' --report '" + report.string() + "'");
  INFO(run.out);
  REQUIRE(run.exit_code == 0);
  return json::parse(run.out);
}

// Both planted defects found within `max_error_mm`, nothing else reported.
// `pose_error_mm`: the bound of each field's mean pose error on the part.
void check_report(const Daemon& daemon, const json& job, const std::string& method = "pnp", double max_error_mm = 1.0,
                  double pose_error_mm = 0.5) {
  const json& report = job["report"];
  const json truth = grade(daemon.scene_file(), job);
  INFO(truth.dump(1) + "\n" + report["defects"].dump(1).substr(0, 3000));
  // First, so that a truncated log still shows them, each with the report's own
  // entry (area, contrast, layers, fields, depth) and the fields' poses: a false
  // call after a resumed field has been seen twice in the heartbeat matrix.
  std::string false_entries;
  for (const json& fp : truth["false_positives"]) {
    for (const json& d : report["defects"]) {
      if (d["id"] != fp["defect"]) continue;
      json brief = d;
      brief.erase("outline_mm");
      false_entries += brief.dump() + "\n";
    }
  }
  INFO("false positives: " + truth["false_positives"].dump() + "\n" + false_entries +
       (false_entries.empty() ? "" : "fields: " + report["fields"].dump()));
  if (const char* keep = std::getenv("THERMOCELL_E2E_KEEP"); keep != nullptr && !truth["false_positives"].empty()) {
    fs::copy(job["dir"].get<std::string>(), fs::path(keep) / fs::path(job["dir"].get<std::string>()).filename(),
             fs::copy_options::recursive);
    std::ofstream(fs::path(keep) / (fs::path(job["dir"].get<std::string>()).filename().string() + ".log")) << daemon.log_tail();
  }
  CHECK(truth["planted_expected"] == 2);
  CHECK(truth["planted_found"] == 2);
  CHECK(truth["false_positives"].empty());
  for (const json& m : truth["matches"]) {
    if (!m.value("fragment", false)) CHECK(m["localisation_error_mm"].get<double>() < max_error_mm);
  }
  // The robot's pose in every field, and the robot method's, within the largest
  // error the scene's robot model can make (the grader's bound).
  CHECK(truth["robot_error"]["robot_pose_within_bound"] == 2);
  if (method == "robot") CHECK(truth["robot_error"]["robot_method_within_bound"] == 2);
  REQUIRE(report["fields"].size() == 2);
  for (const json& f : report["fields"]) {
    CHECK(f["pose_method"] == method);
    if (method != "robot") CHECK(f["spots_found"] == 9);
    CHECK(f["pose_error_mm"]["mean_mm"].get<double>() < pose_error_mm);
    // The scene's 12 stuck pixels, less any on the image's border, found and
    // replaced in every field.
    CHECK(f["unmodulated_pixels"].get<int>() >= 10);
    CHECK(f["unmodulated_pixels"].get<int>() <= 12);
  }
  CHECK(report["devices"]["frames_lost"] == 0);
}

std::map<std::string, std::string> folder_contents(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) {
    std::ifstream in(e.path(), std::ios::binary);
    out[e.path().filename().string()] = std::string(std::istreambuf_iterator<char>(in), {});
  }
  return out;
}

// A planted defect's true edge on the plate, sampled every `step_mm`, with its
// outward normal: a circle of its diameter, or a square of its side along the
// fibres (x here), as the scene renders them. A square's corners are rounded by the
// heat's spread: its sides only, 3 mm clear of the corners.
struct EdgePoint {
  Eigen::Vector2d point, normal;
};

std::vector<EdgePoint> true_edge(const thermocell::config::PlantedDefect& d, double step_mm) {
  const Eigen::Vector2d c = d.center_in_part.head<2>();
  const double half = d.size_mm / 2;
  std::vector<EdgePoint> out;
  if (d.shape == thermocell::config::PlantedDefect::Shape::Circle) {
    const int n = static_cast<int>(std::ceil(2 * M_PI * half / step_mm));
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector2d u(std::cos(2 * M_PI * i / n), std::sin(2 * M_PI * i / n));
      out.push_back({c + half * u, u});
    }
    return out;
  }
  for (const Eigen::Vector2d& n : {Eigen::Vector2d(1, 0), Eigen::Vector2d(-1, 0), Eigen::Vector2d(0, 1), Eigen::Vector2d(0, -1)}) {
    const Eigen::Vector2d along(-n.y(), n.x());
    for (double s = -half + 3; s <= half - 3 + 1e-9; s += step_mm) out.push_back({c + half * n + s * along, n});
  }
  return out;
}

float bilinear(const std::vector<float>& image, int width, int height, const Eigen::Vector2d& uv) {
  const int u = static_cast<int>(std::floor(uv.x())), v = static_cast<int>(std::floor(uv.y()));
  if (u < 0 || v < 0 || u + 1 >= width || v + 1 >= height) return std::nanf("");
  const float a = static_cast<float>(uv.x() - u), b = static_cast<float>(uv.y() - v);
  const auto at = [&](int x, int y) { return image[static_cast<std::size_t>(y) * width + x]; };
  return (1 - b) * ((1 - a) * at(u, v) + a * at(u + 1, v)) + b * ((1 - a) * at(u, v + 1) + a * at(u + 1, v + 1));
}

// What the simulated projector has lit (its own record, read through the daemon's
// status), rendered by the scene into the IR image of a camera 550 mm above each
// planted defect, with the lines and without. Across each point of the defect's
// true edge the line's ridge must peak within 1 mm of the edge.
void check_projected_outlines(Daemon& daemon) {
  using namespace thermocell;
  const json lit = daemon.status()["simulation"]["projector"]["lit_polylines"];
  const config::SceneConfig scene = config::load_scene(daemon.scene_file());
  REQUIRE(lit.size() == scene.defects.size());
  std::vector<sim::LitPolyline> lines;
  std::vector<Eigen::Vector3d> origins;
  for (const TestProjector& p : kProjectors) origins.push_back(p.position_mm);
  for (const json& line : lit) {
    sim::LitPolyline l;
    for (const json& p : line["points"]) l.points_in_part.emplace_back(p[0].get<double>(), p[1].get<double>(), p[2].get<double>());
    const auto by = std::find_if(kProjectors.begin(), kProjectors.end(), [&](const auto& p) { return line["projector"] == p.name; });
    REQUIRE(by != kProjectors.end());
    l.projector = static_cast<std::size_t>(by - kProjectors.begin());
    // Each outline drawn by the one projector that reaches it: A's on the left, B's on the right.
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    for (const auto& p : l.points_in_part) centre += p / static_cast<double>(l.points_in_part.size());
    CHECK(line["projector"] == (centre.x() < 0 ? "left" : "right"));
    lines.push_back(std::move(l));
  }
  const SteadyClock clock;
  bool drawn = true;
  sim::SceneSources sources;
  sources.lit_polylines = [&] { return drawn ? lines : std::vector<sim::LitPolyline>{}; };
  sim::ThermalScene world(scene, Rigid3d(), sources, clock, origins);
  const CameraIntrinsics& k = scene.camera.true_intrinsics;
  const int w = k.width_px, h = k.height_px;
  for (const config::PlantedDefect& d : scene.defects) {
    const Rigid3d cam_from_part = test::camera_above(Eigen::Vector3d(d.center_in_part.x(), d.center_in_part.y(), 0), 550);
    world.set_fixed_camera(cam_from_part);
    std::vector<std::uint16_t> with(static_cast<std::size_t>(w) * h), without(with.size());
    drawn = true;
    world.render(clock.now(), with.data(), w, h, static_cast<std::size_t>(w));
    drawn = false;
    world.render(clock.now(), without.data(), w, h, static_cast<std::size_t>(w));
    std::vector<float> line(with.size());
    for (std::size_t i = 0; i < line.size(); ++i) line[i] = static_cast<float>(with[i]) - static_cast<float>(without[i]);
    std::vector<float> magnitudes(line.size());
    std::transform(line.begin(), line.end(), magnitudes.begin(), [](float x) { return std::abs(x); });
    std::nth_element(magnitudes.begin(), magnitudes.begin() + magnitudes.size() / 2, magnitudes.end());
    const double sigma = std::max(1.0, 1.4826 * magnitudes[magnitudes.size() / 2]);  // the frames' noise, counts
    const std::vector<EdgePoint> edge = true_edge(d, 1.0);
    int found = 0;
    double worst = 0, sum = 0;
    for (const EdgePoint& e : edge) {
      double best = -1, at = 0;
      for (double s = -3; s <= 3 + 1e-9; s += 0.05) {
        const Eigen::Vector2d q = e.point + s * e.normal;
        const float value = bilinear(line, w, h, project(k, cam_from_part * Eigen::Vector3d(q.x(), q.y(), 0)));
        if (std::isfinite(value) && value > best) {
          best = value;
          at = s;
        }
      }
      if (best < 10 * sigma) continue;
      ++found;
      worst = std::max(worst, std::abs(at));
      sum += std::abs(at);
    }
    INFO("defect " << d.id << ": the line found across " << found << " of " << edge.size() << " edge points, off by "
                   << (found ? sum / found : 0) << " mm mean, " << worst << " mm at most (noise " << sigma << " counts)");
    CHECK(found >= static_cast<int>(0.95 * static_cast<double>(edge.size())));
    CHECK(worst <= 1.0);
    WARN("defect " << d.id << ": projected outline off its true edge by " << (found ? sum / found : 0) << " mm mean, "
                   << worst << " mm max, over " << found << " of " << edge.size() << " edge points");
  }
}

// What the plant's broker received (README "Results to the plant"): the state
// changes, and one result naming the job, its defects where the report has them
// and the report's path.
void check_plant_messages(const thermocell::test::MqttRecorder& plant, const std::string& id, const fs::path& job_dir) {
  REQUIRE(thermocell::test::eventually([&] { return !plant.on("thermocell/e2e-cell/result").empty(); }, 5000ms));
  const auto results = plant.on("thermocell/e2e-cell/result");
  CHECK(results.size() == 1);
  const json& result = results.front().payload;
  std::ifstream in(job_dir / "report.json");
  const json report = json::parse(in);
  CHECK(result["job"] == id);
  CHECK(result["cell"] == "e2e-cell");
  CHECK(result["result"] == "defects_found");
  CHECK(fs::equivalent(result["report"].get<std::string>(), job_dir / "report.json"));
  REQUIRE(result["defect_count"] == report["defects"].size());
  REQUIRE(result["defects"].size() == report["defects"].size());
  for (std::size_t i = 0; i < report["defects"].size(); ++i) {
    CHECK(result["defects"][i]["id"] == report["defects"][i]["id"]);
    CHECK(result["defects"][i]["centroid_mm"] == report["defects"][i]["centroid_mm"]);
    CHECK(result["defects"][i]["depth_mm"] == report["defects"][i]["depth_estimate"]["depth_mm"]);
  }
  std::vector<std::string> states;
  for (const auto& m : plant.on("thermocell/e2e-cell/state")) states.push_back(m.payload.value("state", "?"));
  INFO(json(states).dump());
  CHECK(std::find(states.begin(), states.end(), "Resetting") != states.end());
  CHECK(std::find(states.begin(), states.end(), "Execute") != states.end());
  REQUIRE_FALSE(states.empty());
  CHECK(states.back() == "Complete");
  CHECK(plant.on("thermocell/e2e-cell/state").back().payload["job"] == id);
}

}  // namespace

// report.html: one file with nothing fetched from outside, the defect table as the
// report has it, signature lines; report.pdf printed from it, read back by poppler
// (pdftotext for its words, pdftoppm for its first page as a picture).
void check_report_document(const fs::path& job_dir, const json& report) {
  std::ifstream in(job_dir / "report.html");
  const std::string html((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  REQUIRE(!html.empty());
  for (const char* outside : {"src=\"http", "href=\"http", "src=\"/", "url(http"}) {
    INFO(outside);
    CHECK(html.find(outside) == std::string::npos);
  }
  CHECK_THAT(html, Catch::Contains("<table id=\"defect-table\">") && Catch::Contains("data:image/png;base64,") &&
                       Catch::Contains("Examiner") && Catch::Contains("Approver") && Catch::Contains("THREE.GLTFLoader"));
  for (const json& d : report["defects"]) CHECK_THAT(html, Catch::Contains("<tr><td>D" + std::to_string(d["id"].get<int>()) + "</td>"));

  const fs::path pdf = job_dir / "report.pdf";
  REQUIRE(thermocell::test::eventually([&] { return fs::exists(pdf); }, 60000ms));
  const auto text = thermocell::test::run_command("pdftotext -layout '" + pdf.string() + "' -");
  INFO(text.out);
  REQUIRE(text.exit_code == 0);
  CHECK_THAT(text.out, Catch::Contains("Thermographic inspection report") && Catch::Contains(job_dir.filename().string()) &&
                           Catch::Contains("Defects") && Catch::Contains("Examiner") && Catch::Contains("Approver") &&
                           Catch::Contains("page 1 of"));
  for (const json& d : report["defects"]) {
    // The table's row: the id and the x coordinate to one decimal, as the report has it.
    char x[32];
    std::snprintf(x, sizeof x, "%.1f", d["centroid_mm"][0].get<double>());
    CHECK_THAT(text.out, Catch::Contains("D" + std::to_string(d["id"].get<int>())) && Catch::Contains(x));
  }
  const fs::path png = fs::path(THERMOCELL_TEST_OUTPUT_DIR) / "report" / "page";
  fs::create_directories(png.parent_path());
  const auto rendered = thermocell::test::run_command("pdftoppm -png -r 60 -f 1 -l 2 '" + pdf.string() + "' '" + png.string() + "'");
  REQUIRE(rendered.exit_code == 0);
  // pdftoppm names the pages page-1.png, page-2.png (zero-padded to the page count's digits).
  std::size_t pages = 0;
  for (const auto& entry : fs::directory_iterator(png.parent_path())) {
    if (entry.path().extension() == ".png" && fs::file_size(entry.path()) > 10'000) ++pages;
  }
  CHECK(pages == 2);
}

// The one pipeline (reconstruction/pipeline): the stored job re-processed offline
// by thermocell-recon finds what the cell found, defect for defect, and its layers
// hold the cell's values vertex for vertex.
void check_reprocessed_job(const fs::path& job_dir, const json& report, const fs::path& out) {
  const auto run = thermocell::test::run_command(std::string(THERMOCELL_RECON_BINARY) + " job '" + job_dir.string() + "' --out '" +
                                                 out.string() + "'");
  INFO(run.out);
  REQUIRE(run.exit_code == 0);
  const json offline = json::parse(std::ifstream(out / "report.json"));
  const json& cell = report["defects"];
  REQUIRE(offline["defects"].size() == cell.size());
  for (std::size_t i = 0; i < cell.size(); ++i) {
    INFO("defect " << i << ": cell " << cell[i].dump() << "\noffline " << offline["defects"][i].dump());
    const json& a = cell[i];
    const json& b = offline["defects"][i];
    for (int k = 0; k < 3; ++k) CHECK(std::abs(a["centroid_mm"][k].get<double>() - b["centroid_mm"][k].get<double>()) <= 0.01);
    CHECK(a["depth_class"] == b["depth_class"]);
    REQUIRE(a["depth_estimate"].is_null() == b["depth_estimate"].is_null());
    if (a["depth_estimate"].is_null()) continue;
    CHECK(a["depth_estimate"]["kind"] == b["depth_estimate"]["kind"]);
    CHECK(std::abs(a["depth_estimate"]["depth_mm"].get<double>() - b["depth_estimate"]["depth_mm"].get<double>()) <= 0.01);
  }
  std::size_t layers = 0;
  for (const auto& entry : fs::directory_iterator(job_dir / "model")) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("layers_", 0) != 0 || entry.path().extension() != ".ply") continue;
    ++layers;
    INFO(name);
    const thermocell::LoadedMesh daemon_layer = thermocell::load_mesh(entry.path());
    const thermocell::LoadedMesh offline_layer = thermocell::load_mesh(out / "model" / name);
    REQUIRE(offline_layer.mesh.vertices.size() == daemon_layer.mesh.vertices.size());
    for (const char* property : {"amplitude", "phase_rad", "phase_contrast_deg"}) {
      INFO(property);
      const std::vector<float>& a = daemon_layer.vertex_properties.at(property);
      const std::vector<float>& b = offline_layer.vertex_properties.at(property);
      REQUIRE(a.size() == b.size());
      std::size_t differ = 0;
      for (std::size_t v = 0; v < a.size(); ++v) {
        const bool same = (std::isnan(a[v]) && std::isnan(b[v])) || std::abs(a[v] - b[v]) <= 1e-6f;
        differ += same ? 0 : 1;
      }
      CHECK(differ == 0);
    }
  }
  CHECK(layers == report["layers"].size());
}

// The scene's plate as a certified reference standard (its two defects the
// certificate's inserts, `shift_mm` moving the first along x): the job is then a
// verification of the cell on it.
fs::path write_certificate(const fs::path& file, double shift_mm = 0) {
  std::ofstream(file)
      << "format: thermocell-standard-v1\nid: E2E-BLOCK\nissuer: the e2e test\ndate: 2026-01-01\n"
         "expiry: 2099-12-31\n"
         "part:\n  surface: {kind: flat_plate, length_mm: 320, width_mm: 200, vertex_spacing_mm: 2}\n"
         "material: {name: CFRP, diffusivity_mm2_s: 0.4, conductivity_w_mk: 0.6, thickness_mm: 4, emissivity: 0.92}\n"
         "inserts:\n"
      << "  - {id: A, shape: circle, size_mm: 18, center_mm: [" << -60 + shift_mm
      << ", 20, 0], depth_mm: 0.3, kind: air_gap}\n"
      << "  - {id: B, shape: square, size_mm: 18, center_mm: [70, -25, 0], depth_mm: 0.4, kind: air_gap}\n"
         "tolerances: {position_mm: 2, depth_mm: 0.3, depth_pct: 25}\n";
  return file;
}

// The job as measured POD data (thermocell-sim pod --from-jobs) and as a verification
// (controller::verify): both inserts hits far above the threshold, the verdict a
// pass; the same job against a certificate whose insert A lies 6 mm off fails, A named.
void check_as_reference_standard(const fs::path& job_dir, const json& report, const fs::path& dir) {
  const fs::path certificate = write_certificate(dir / "block.yaml");
  const auto run = thermocell::test::run_command(std::string(THERMOCELL_SIM_BINARY) + " pod --from-jobs '" +
                                                 job_dir.string() + "' --standard '" + certificate.string() +
                                                 "' --out '" + (dir / "pod").string() + "'");
  INFO(run.out);
  REQUIRE(run.exit_code == 0);
  const json summary = json::parse(run.out.substr(run.out.find('{')));
  CHECK(summary["observations"] == 2);
  CHECK(summary["hits"] == 2);
  CHECK(summary["false_calls"] == 0);
  std::ifstream csv(dir / "pod/pod.csv");
  const std::string csv_text((std::istreambuf_iterator<char>(csv)), std::istreambuf_iterator<char>());
  const std::vector<thermocell::sim::PodInsert> rows = thermocell::sim::read_pod_csv(csv_text, "pod.csv");
  REQUIRE(rows.size() == 2);
  for (const auto& r : rows) CHECK(r.a_hat > 5);
  CHECK(json::parse(std::ifstream(dir / "pod/pod.json"))["study"]["standard"] == "E2E-BLOCK");

  const auto standard = thermocell::config::load_standard(certificate);
  const auto verdict = thermocell::controller::verify(standard, report, "2026-12-25");
  INFO(to_json(verdict).dump(1));
  CHECK(verdict.pass);
  const auto moved = thermocell::controller::verify(
      thermocell::config::load_standard(write_certificate(dir / "moved.yaml", 6)), report, "2026-12-25");
  CHECK_FALSE(moved.pass);
  REQUIRE(moved.problems.size() == 1);
  CHECK_THAT(moved.problems[0], Catch::Contains("insert A: found") && Catch::Contains("from its certified centre"));
}

TEST_CASE("Dry run: a complete inspection finds the planted defects where they are", "[e2e]") {
  thermocell::test::TempDir dir;
  thermocell::test::MqttBroker broker(kPlantBrokerPort);
  const thermocell::test::MqttRecorder plant(kPlantBrokerPort, "thermocell/e2e-cell/#");
  Daemon daemon(dir, DaemonOptions{"", false, {{"report_pdf: false", "report_pdf: true"}}});
  daemon.start();
  const std::string id = start_job(daemon);
  REQUIRE(daemon.reach("Complete", 90000ms));
  const json job = daemon.job(id);
  REQUIRE(job["ok"] == true);
  check_report(daemon, job);
  check_plant_messages(plant, id, job["dir"].get<std::string>());
  const fs::path job_dir = job["dir"].get<std::string>();
  for (const char* f : {"plan.yaml", "journal.jsonl", "report.json", "model/model.glb", "model/model.wrl", "model/coverage.ply",
                        "fields/1/amplitude_0.4.tiff", "fields/1/phase_0.4.tiff", "fields/2/spots.json", "fields/2/pose.json"}) {
    INFO(f);
    CHECK(fs::exists(job_dir / f));
  }
  // The plan's CAD overlay is in the model (its glTF JSON names it).
  std::ifstream glb(job_dir / "model/model.glb", std::ios::binary);
  const std::string model((std::istreambuf_iterator<char>(glb)), std::istreambuf_iterator<char>());
  CHECK_THAT(model, Catch::Contains("\"overlay: welds\"") && Catch::Contains("\"stringer\""));
  check_report_document(job_dir, job["report"]);
  check_reprocessed_job(job_dir, job["report"], dir.path() / "reprocessed");
  check_as_reference_standard(job_dir, job["report"], dir.path());
  // The PLC sees the result, and has nothing to resume.
  CHECK(daemon.status()["defects"] == 2);
  const auto resume = plc("resume", 1);
  INFO(resume.out);
  CHECK(resume.exit_code != 0);
  CHECK_THAT(resume.out, Catch::Contains("nothing to resume"));

  // The outlines, drawn by the projector on the part (thermocellctl project).
  const std::string ctl = std::string(THERMOCELL_CTL_BINARY) + " --socket '" + (dir.path() / "ctl.sock").string() + "' ";
  const auto projected = thermocell::test::run_command(ctl + "project " + id + " --all");
  INFO(projected.out);
  REQUIRE(projected.exit_code == 0);
  CHECK(daemon.status()["projection"]["state"] == "lit");
  check_projected_outlines(daemon);
  const auto unknown = thermocell::test::run_command(ctl + "project " + id + " --defect 99");
  CHECK(unknown.exit_code == 3);
  CHECK_THAT(unknown.out, Catch::Contains("no defect 99"));
  const auto blanked = thermocell::test::run_command(ctl + "project --off");
  CHECK(blanked.exit_code == 0);
  CHECK(daemon.status()["simulation"]["projector"]["lit_polylines"].empty());
  CHECK(daemon.stop(SIGTERM) == 0);
  // Stopped: the plant's retained state says so.
  const thermocell::test::MqttRecorder after(kPlantBrokerPort, "thermocell/e2e-cell/state");
  REQUIRE(thermocell::test::eventually([&] { return !after.messages().empty(); }, 5000ms));
  CHECK(after.messages().back().payload["state"] == "offline");
}

// The screenshots are the test's output (build/PRESET/test-output/browser), kept for
// people to look at: 1-live.png mid-job, 2-complete.png with the defects, 3-focused.png
// after the click, 4-report.png the job's report.html.
void keep_screenshot(thermocell::test::Chromium& browser, const std::string& name) {
  const fs::path dir = fs::path(THERMOCELL_TEST_OUTPUT_DIR) / "browser";
  fs::create_directories(dir);
  std::ofstream(dir / name, std::ios::binary) << browser.screenshot_png();
}

TEST_CASE("Dry run: the live page in a real browser follows the job, shows the defects and focuses a clicked one", "[e2e][browser]") {
  using thermocell::test::Chromium;
  REQUIRE(Chromium::available());  // tools/lib.sh installs Debian's chromium
  thermocell::test::TempDir dir;
  Daemon daemon(dir);
  daemon.start();
  Chromium browser(dir.path() / "chromium", 1400, 1800);
  const auto page = [&](const std::string& expression) { return browser.evaluate(expression); };
  const auto body = [&](const std::string& key) {
    const json v = page("(document.body && document.body.dataset." + key + ") || ''");  // null while it loads
    return v.is_string() ? v.get<std::string>() : std::string();
  };
  browser.navigate("http://127.0.0.1:" + std::to_string(kWebPort) + "/");
  REQUIRE(thermocell::test::eventually([&] { return body("state") == "Stopped"; }, 20000ms));
  CHECK(page("typeof THREE") == "object");  // three.js came from the daemon, not a CDN

  const std::string id = start_job(daemon);
  // The state advances as the daemon's does, and the model grows field by field.
  REQUIRE(thermocell::test::eventually([&] { return body("state") == "Execute"; }, 30000ms));
  // At least one field in (a slow build may see the second arrive before it looks).
  const bool grew = thermocell::test::eventually([&] { return !body("fieldsShown").empty() && body("fieldsShown") != "0"; }, 60000ms);
  if (!grew) {
    UNSCOPED_INFO("the page's errors: " << page("JSON.stringify(thermocell.errors)").dump() << "\nthe daemon's log ends:\n"
                                        << daemon.log_tail());
  }
  REQUIRE(grew);
  CHECK(body("modelSource") == "live");
  CHECK(page("document.getElementById('progress').textContent").get<std::string>().find("of 2 done") != std::string::npos);
  CHECK(thermocell::test::eventually([&] { return page("document.getElementById('live').naturalWidth").get<int>() > 0; }, 10000ms));
  // The last field's amplitude and phase at each of the plan's frequencies.
  CHECK(page("document.querySelectorAll('#field-images img').length") == 2 * page("thermocell.model.layers.length").get<int>());
  CHECK(page("thermocell.model.layers.length") == 2);
  CHECK(page("document.querySelectorAll('#devices tr.up').length").get<int>() >= 5);
  keep_screenshot(browser, "1-live.png");

  REQUIRE(daemon.reach("Complete", 90000ms));
  const json report = daemon.job(id)["report"];
  const std::size_t defects = report["defects"].size();
  REQUIRE(defects == 2);
  // The finished job's model, its defects listed as the report has them.
  REQUIRE(thermocell::test::eventually([&] { return body("modelSource") == "job" && body("defectsShown") == "2"; }, 30000ms));
  CHECK(body("state") == "Complete");
  CHECK(body("job") == id);
  CHECK(page("document.getElementById('jobs').textContent").get<std::string>().find(id) != std::string::npos);
  CHECK(page("thermocell.model.layers.length") == report["layers"].size());
  CHECK(page("thermocell.errors.length") == 0);
  keep_screenshot(browser, "2-complete.png");

  // A real click (the mouse, at the list item's place) focuses the view on defect 2.
  const json at = page("(() => { const li = document.querySelector('#defects li[data-defect=\"2\"]'); li.scrollIntoView();"
                       " const r = li.getBoundingClientRect(); return [r.x + r.width / 2, r.y + r.height / 2]; })()");
  browser.click(at[0].get<double>(), at[1].get<double>());
  REQUIRE(thermocell::test::eventually([&] { return page("thermocell.focused") == 2; }, 5000ms));
  json centroid;
  for (const json& d : report["defects"]) {
    if (d["id"] == 2) centroid = d["centroid_mm"];
  }
  const json target = page("thermocell.view_target()");
  for (int k = 0; k < 3; ++k) CHECK(target[k].get<double>() == Approx(centroid[k].get<double>()).margin(1e-3));
  page("document.getElementById('view').scrollIntoView()");
  keep_screenshot(browser, "3-focused.png");

  // The job's report.html opens from its folder, offline, with its defect table and 3D view.
  const fs::path html = fs::path(daemon.job(id)["dir"].get<std::string>()) / "report.html";
  browser.navigate("file://" + html.string());
  REQUIRE(thermocell::test::eventually([&] { return page("document.querySelectorAll('#layer3d option').length") == report["layers"].size(); },
                                       20000ms));
  CHECK(page("document.querySelectorAll('#defect-table tr').length") == defects + 1);
  CHECK(page("document.querySelector('#view3d canvas') !== null") == true);
  keep_screenshot(browser, "4-report.png");

  // The daemon served the browser throughout and still answers.
  CHECK(daemon.state() == "Complete");
}

namespace {

// The fault matrix: a fault set while `field` is in `phase`.
struct FaultCase {
  const char* fault;
  int field;
  const char* phase;
  const char* reason;  // what the stop reason starts with
};

// Each case on one daemon: the fault ends the run in Aborted with its reason and
// the lamps off, field 1 stays complete; with the fault cleared, Clear, Reset and
// resume reach the same result as a run without fault.
// From Aborted: Clear, Reset, and Resume of job `id` to Complete with the same
// report as a clean run.
void resume_to_the_end(Daemon& daemon, const std::string& id) {
  REQUIRE(daemon.ask({{"command", "clear"}})["ok"] == true);
  REQUIRE(daemon.reach("Stopped", 20000ms));
  // An off the failing device did not confirm holds Reset until a later read
  // confirms it (its watchdog, or the link back).
  REQUIRE(thermocell::test::eventually([&] { return !daemon.status().contains("alarms"); }, 10000ms));
  REQUIRE(daemon.ask({{"command", "reset"}})["ok"] == true);
  REQUIRE(daemon.reach("Idle", 30000ms));
  const json resumed = daemon.ask({{"command", "resume"}, {"job", id}});
  INFO(resumed.dump());
  REQUIRE(resumed["ok"] == true);
  REQUIRE(daemon.reach("Complete", 60000ms));
  check_report(daemon, daemon.job(id));
}

// How often the job's journal says `field` was measured void and measured again.
int voids_of(const json& job, int field) {
  std::ifstream in(fs::path(job["dir"].get<std::string>()) / "journal.jsonl");
  int voids = 0;
  for (std::string line; std::getline(in, line);) {
    const json record = json::parse(line, nullptr, false);
    if (record.is_object() && record.value("event", "") == "field_void" && record.value("field", 0) == field) ++voids;
  }
  return voids;
}

void run_fault_matrix(const std::vector<FaultCase>& cases) {
  thermocell::test::TempDir dir;
  Daemon daemon(dir);
  daemon.start();
  for (const FaultCase& c : cases) {
    DYNAMIC_SECTION(c.fault << " in field " << c.field << " " << c.phase) {
      const std::string id = start_job(daemon);
      REQUIRE(thermocell::test::eventually(
          [&] {
            const json s = daemon.status();
            return s["current_field"] == c.field && s["phase"] == c.phase;
          },
          30000ms));
      const int voids_before = voids_of(daemon.job(id), c.field);
      REQUIRE(daemon.ask({{"command", "simulate"}, {"fault", c.fault}, {"on", true}})["ok"] == true);
      REQUIRE(daemon.reach("Aborted", 30000ms));
      const json s = daemon.status();
      INFO(s.dump());
      CHECK_THAT(s["stop_reason"].get<std::string>(), Catch::StartsWith(c.reason));
      // Off at the device: the simulated controller's setpoint (by the driver's
      // off, or by the device's watchdog where the link is gone), then its
      // radiation, after the filament's lag.
      CHECK(lamps_dark(daemon));
      // A fault in field 1's lock-in that only the next move finds leaves field 1
      // complete. Unless the daemon voided that record itself (its camera fell
      // behind on a loaded host) and measured field 1 again: then that move found
      // the fault, and field 1 is rightly not complete.
      json complete = json::array({1});
      if (c.field == 1 && voids_of(daemon.job(id), 1) > voids_before) {
        WARN("field 1's record was void (its journal says why) and field 1 was measured again; that move found the fault");
        complete = json::array();
      }
      CHECK(daemon.job(id)["fields_complete"] == complete);

      REQUIRE(daemon.ask({{"command", "simulate"}, {"fault", c.fault}, {"on", false}})["ok"] == true);
      resume_to_the_end(daemon, id);
    }
  }
}

}  // namespace

TEST_CASE("Dry run fault matrix: lamps over-temperature, dropping, silent or answering exceptions, in each phase", "[e2e]") {
  run_fault_matrix({{"lamp_over_temperature", 2, "ReferencePoints", "lamps"},
                    {"lamps_drop", 2, "LockIn", "lamps"},
                    {"lamp_over_temperature", 2, "LockIn", "lamps"},
                    {"lamps_silent", 2, "ReferencePoints", "lamps"},
                    {"lamps_silent", 2, "LockIn", "lamps"},
                    {"lamps_garbage", 2, "ReferencePoints", "lamps"},
                    {"lamps_garbage", 2, "LockIn", "lamps"}});
}

TEST_CASE("Dry run fault matrix: the camera vanishing or freezing, in each phase", "[e2e]") {
  run_fault_matrix({{"camera_vanish", 2, "ReferencePoints", "camera"},
                    {"camera_vanish", 2, "LockIn", "camera"},
                    {"camera_freeze", 2, "ReferencePoints", "camera"},
                    {"camera_freeze", 2, "LockIn", "camera"}});
}

// The projector only matters while it projects: dropped during a lock-in run it
// reconnects and blanks, and the run goes on.
TEST_CASE("Dry run fault matrix: the projector dropping, silent or answering garbage, while it projects", "[e2e]") {
  run_fault_matrix({{"projector_drop", 2, "ReferencePoints", "projector"},
                    {"projector_silent", 2, "ReferencePoints", "projector"},
                    {"projector_garbage", 2, "ReferencePoints", "projector"}});
}

// The robot's link is quiet while it stands: a robot that stops answering, or
// answers garbage, during field 1's lock-in is found by field 2's move.
TEST_CASE("Dry run fault matrix: robot E-stop and link drop in each phase, a silent or garbage link at the next move", "[e2e]") {
  run_fault_matrix({{"robot_estop", 2, "ReferencePoints", "robot"},
                    {"robot_drop", 2, "ReferencePoints", "robot"},
                    {"robot_drop", 2, "LockIn", "robot"},
                    {"robot_estop", 2, "LockIn", "robot"},
                    {"robot_silent", 1, "LockIn", "robot"},
                    {"robot_garbage", 1, "LockIn", "robot"}});
}

TEST_CASE("Dry run fault matrix: an exception out of an event-loop handler aborts the job safe, the daemon goes on", "[e2e]") {
  run_fault_matrix({{"handler_exception", 2, "LockIn", "sequencer"}});
}

TEST_CASE("Dry run fault matrix: PLC heartbeat loss in each phase", "[e2e]") {
  run_fault_matrix({{"plc_heartbeat_loss", 2, "ReferencePoints", "plc"}, {"plc_heartbeat_loss", 2, "LockIn", "plc"}});
}

TEST_CASE("Dry run: a stale PLC heartbeat with no job open is a warning, and Start waits for the heartbeat", "[e2e]") {
  thermocell::test::TempDir dir;
  Daemon daemon(dir);
  daemon.start();
  press_reset(daemon);
  REQUIRE(daemon.reach("Idle", 20000ms));
  const auto plc_warnings = [] {
    const auto seen = plc("status");
    INFO(seen.out);
    REQUIRE(seen.exit_code == 0);
    return json::parse(seen.out)["warnings"].get<int>();
  };
  CHECK((plc_warnings() & 2) == 0);

  REQUIRE(daemon.ask({{"command", "simulate"}, {"fault", "plc_heartbeat_loss"}})["ok"] == true);
  REQUIRE(thermocell::test::eventually([&] { return daemon.status()["plc_heartbeat_stale"] == true; }, 5000ms));
  // Register 105 bit 1, as the PLC reads it.
  CHECK(thermocell::test::eventually([&] { return (plc_warnings() & 2) == 2; }, 2000ms));
  std::this_thread::sleep_for(1500ms);  // several stale periods of 300 ms
  CHECK(daemon.state() == "Idle");
  const json refused = daemon.ask({{"command", "start"}, {"plan", "1"}});
  CHECK(refused["ok"] == false);
  CHECK_THAT(refused.value("error", ""), Catch::Contains("heartbeat"));
  CHECK(daemon.ask({{"command", "jobs"}})["jobs"].empty());  // a refused Start leaves no job behind

  REQUIRE(daemon.ask({{"command", "simulate"}, {"fault", "plc_heartbeat_loss"}, {"on", false}})["ok"] == true);
  REQUIRE(thermocell::test::eventually([&] { return daemon.status()["plc_heartbeat_stale"] == false; }, 5000ms));
  CHECK(thermocell::test::eventually([&] { return (plc_warnings() & 2) == 0; }, 2000ms));  // the next publication
  const json started = daemon.ask({{"command", "start"}, {"plan", "1"}});
  INFO(started.dump());
  CHECK(started["ok"] == true);
  CHECK(daemon.reach("Execute", 20000ms));
}

// On a small filesystem of the test's own (tests/support/small_filesystem.hpp).
TEST_CASE("A full disk ends the field safe with a storage fault, and the job resumes once space is back", "[e2e][storage]") {
  thermocell::test::TempDir dir;
  const thermocell::test::SmallFilesystem filesystem(dir.path() / "jobs", "48m");
  if (!filesystem.mounted()) return;
  const fs::path jobs = filesystem.path();
  const std::string root_line = "jobs_root: " + jobs.string() + "\n";
  Daemon daemon(dir, DaemonOptions{"", false, {{root_line, root_line + "  min_free_gb: 0\n"}}});
  daemon.start();
  const std::string id = start_job(daemon);
  const bool second_field = thermocell::test::eventually(
      [&] {
        const json s = daemon.status();
        return s["current_field"] == 2 && s["phase"] == "LockIn";
      },
      30000ms);
  if (!second_field) UNSCOPED_INFO("no lock-in in field 2; the daemon: " << daemon.status().dump() << "\n" << daemon.log_tail());
  REQUIRE(second_field);
  // Fill what is left, as another writer on the same disk would.
  {
    std::ofstream filler(jobs / "filler", std::ios::binary);
    const std::string chunk(1 << 20, 'x');
    while (filler.write(chunk.data(), static_cast<std::streamsize>(chunk.size())) && filler.flush()) {
    }
  }
  REQUIRE(daemon.reach("Aborted", 30000ms));
  const json s = daemon.status();
  INFO(s.dump());
  CHECK_THAT(s["stop_reason"].get<std::string>(), Catch::StartsWith("storage"));
  CHECK_THAT(s["stop_reason"].get<std::string>(), Catch::Contains("No space left on device"));
  CHECK(lamps_dark(daemon));
  CHECK(daemon.job(id)["fields_complete"] == json::array({1}));

  fs::remove(jobs / "filler");
  resume_to_the_end(daemon, id);
}

TEST_CASE("Lamps that ignore the off raise an alarm and block Reset until their watchdog darkens them", "[e2e][lamps]") {
  thermocell::test::TempDir dir;
  // A 40 s watchdog on the scaled clock: a second or two of real time, so that the alarm
  // holds long enough to be seen.
  Daemon daemon(dir, DaemonOptions{"", false, {{"watchdog_ms: 5000", "watchdog_ms: 40000"}}});
  daemon.start();
  start_job(daemon);
  REQUIRE(thermocell::test::eventually([&] { return daemon.status()["phase"] == "LockIn"; }, 30000ms));
  // The phase begins with the stream; the lamps come on after it.
  REQUIRE(thermocell::test::eventually(
      [&] { return daemon.status()["simulation"]["lamps"]["setpoint_pct"].get<double>() > 0; }, 10000ms));
  REQUIRE(daemon.ask({{"command", "simulate"}, {"fault", "lamps_ignore_off"}})["ok"] == true);
  const int trips = daemon.status()["simulation"]["lamps"]["watchdog_trips"].get<int>();
  REQUIRE(daemon.ask({{"command", "abort"}})["ok"] == true);
  REQUIRE(daemon.reach("Aborted", 20000ms));

  const json alarmed = daemon.status();
  INFO(alarmed.dump());
  REQUIRE(alarmed.value("alarms", json::array()).size() == 1);
  CHECK_THAT(alarmed["alarms"][0].get<std::string>(), Catch::Contains("off not confirmed"));
  CHECK(alarmed["simulation"]["lamps"]["setpoint_pct"].get<double>() > 0);  // the device kept the power
  const auto plc_warnings = [] { return json::parse(plc("status").out)["warnings"].get<int>(); };
  CHECK(thermocell::test::eventually([&] { return (plc_warnings() & 4) == 4; }, 2000ms));
  REQUIRE(daemon.ask({{"command", "clear"}})["ok"] == true);
  REQUIRE(daemon.reach("Stopped", 20000ms));
  const json refused = daemon.ask({{"command", "reset"}});
  CHECK(refused["ok"] == false);
  CHECK_THAT(refused.value("error", ""), Catch::Contains("the lamps may be on"));

  // Silence from the daemon: the device's own watchdog switches the power off, and
  // the daemon's next check confirms it.
  CHECK(thermocell::test::eventually(
      [&] {
        const json device = daemon.status()["simulation"]["lamps"];
        return device["watchdog_trips"].get<int>() == trips + 1 && device["setpoint_pct"].get<double>() == 0;
      },
      10000ms));
  CHECK(thermocell::test::eventually([&] { return !daemon.status().contains("alarms"); }, 10000ms));
  CHECK(thermocell::test::eventually([&] { return (plc_warnings() & 4) == 0; }, 2000ms));
  REQUIRE(daemon.ask({{"command", "simulate"}, {"fault", "lamps_ignore_off"}, {"on", false}})["ok"] == true);
  CHECK(daemon.ask({{"command", "reset"}})["ok"] == true);
  CHECK(daemon.reach("Idle", 20000ms));
}

TEST_CASE("Lamps left on by a killed daemon are off at the next start, before any Reset", "[e2e][lamps]") {
  thermocell::test::TempDir dir;
  ExternalLamps lamps(dir);
  lamps.leave_on(50);
  REQUIRE(thermocell::test::eventually([&] { return lamps.last()["commanded_pct"].get<double>() > 49; }, 2000ms));
  Daemon daemon(dir, DaemonOptions{"", true, {}});
  daemon.start();
  // Read at the device: its setpoint register, then the filament's radiation.
  CHECK(thermocell::test::eventually([&] { return lamps.last()["commanded_pct"].get<double>() == 0; }, 1000ms));
  CHECK(thermocell::test::eventually([&] { return lamps.last()["radiated_pct"].get<double>() < 0.5; }, 3000ms));
  CHECK(daemon.state() == "Stopped");  // nobody pressed Reset
}

TEST_CASE("Lamps under a daemon killed with SIGKILL during lock-in go dark by the device's watchdog", "[e2e][lamps]") {
  thermocell::test::TempDir dir;
  ExternalLamps lamps(dir);
  Daemon daemon(dir, DaemonOptions{"", true, {}});
  daemon.start();
  start_job(daemon);
  const bool locked = thermocell::test::eventually([&] { return daemon.status()["phase"] == "LockIn"; }, 60000ms);
  if (!locked) UNSCOPED_INFO("no lock-in; the daemon: " << daemon.status().dump() << "\n" << daemon.log_tail());
  REQUIRE(locked);
  const bool lit = thermocell::test::eventually([&] { return lamps.last()["commanded_pct"].get<double>() > 5; }, 20000ms);
  if (!lit) UNSCOPED_INFO("the lamps never came on; the daemon: " << daemon.status().dump() << "\n" << daemon.log_tail());
  REQUIRE(lit);
  const json before = lamps.last();
  CHECK(WIFSIGNALED(daemon.stop(SIGKILL)));
  REQUIRE(thermocell::test::eventually([&] { return lamps.last()["commanded_pct"].get<double>() == 0; }, 5000ms));
  // The first line of the device's record at 0 %, against its last one with the
  // daemon alive: within the cell's watchdog_ms (1000), plus the record's 10 ms
  // sampling and the simulator's 2 ms physics step.
  json dark;
  for (const json& line : lamps.lines()) {
    if (line["t_ms"].get<long>() > before["t_ms"].get<long>() && line["commanded_pct"].get<double>() == 0) {
      dark = line;
      break;
    }
  }
  REQUIRE_FALSE(dark.is_null());
  INFO("last alive " << before.dump() << ", first dark " << dark.dump());
  CHECK(dark["t_ms"].get<long>() - before["t_ms"].get<long>() <= 1000 + 50);
  CHECK(dark["watchdog_trips"].get<int>() == before["watchdog_trips"].get<int>() + 1);
}

TEST_CASE("Dry run: kill -9 at any moment leaves a job the PLC resumes without touching what was complete", "[e2e]") {
  struct Moment {
    const char* name;
    const char* state;  // the cell's state when killed
    int field;          // with Execute: the field and its phase
    const char* phase;
    int fields_complete;
  };
  const Moment moments[] = {{"field 2 reference points", "Execute", 2, "ReferencePoints", 1},
                            {"field 2 lock-in", "Execute", 2, "LockIn", 1},
                            {"building the model", "Completing", 0, "", 2}};
  for (const Moment& m : moments) {
    DYNAMIC_SECTION("killed during " << m.name) {
      thermocell::test::TempDir dir;
      Daemon daemon(dir);
      daemon.start();
      const std::string id = start_job(daemon);
      const fs::path fields = fs::path(daemon.job(id)["dir"].get<std::string>()) / "fields";
      REQUIRE(thermocell::test::eventually(
          [&] {
            const json s = daemon.status();
            return s["state"] == m.state && (m.field == 0 || (s["current_field"] == m.field && s["phase"] == m.phase));
          },
          30000ms));
      // Field 1, once its reconstruction has written the pose, must come through
      // the crash and the resume byte for byte.
      REQUIRE(thermocell::test::eventually([&] { return daemon.status().value("fields_reconstructed", 0) >= 1; }, 10000ms));
      const auto before = folder_contents(fields / "1");
      const int killed = daemon.stop(SIGKILL);
      CHECK(WIFSIGNALED(killed));

      daemon.start();
      CHECK(daemon.state() == "Stopped");
      REQUIRE(thermocell::test::eventually([&] { return ready_for_reset(daemon); }, 10000ms));
      const json jobs = daemon.ask({{"command", "jobs"}});
      REQUIRE(jobs["jobs"].size() == 1);
      CHECK(jobs["jobs"][0]["resumable"] == true);
      CHECK(jobs["jobs"][0]["fields_complete"] == m.fields_complete);
      // The PLC resumes it: Reset, then Resume of plan 1.
      const auto reset = plc("reset", 1);
      INFO(reset.out);
      REQUIRE(reset.exit_code == 0);
      REQUIRE(daemon.reach("Idle", 30000ms));
      const auto resume = plc("resume", 1);
      INFO(resume.out);
      REQUIRE(resume.exit_code == 0);
      REQUIRE(daemon.reach("Complete", 60000ms));
      CHECK(daemon.status()["job"] == id);
      check_report(daemon, daemon.job(id));
      CHECK(folder_contents(fields / "1") == before);
      CHECK(daemon.stop(SIGTERM) == 0);
    }
  }
}

TEST_CASE("Dry run: the robot and the hybrid pose methods find the defects within their errors", "[e2e]") {
  thermocell::test::TempDir dir;
  Daemon daemon(dir);
  daemon.start();
  SECTION("robot: the kinematic chain and the hand-eye, no laser points") {
    const std::string id = start_job(daemon, "2");
    REQUIRE(daemon.reach("Complete", 90000ms));
    // The simulated robot misses by 0.5-2.6 mm, the hand-eye adds its error.
    check_report(daemon, daemon.job(id), "robot", 3.5, 3.5);
  }
  SECTION("hybrid: the robot pose refined by the laser points") {
    const std::string id = start_job(daemon, "3");
    REQUIRE(daemon.reach("Complete", 90000ms));
    const json job = daemon.job(id);
    const json& report = job["report"];
    check_report(daemon, job, "hybrid");
    // Both poses are kept; their disagreement is the cell's health figure.
    for (const json& f : report["fields"]) CHECK(f["robot_vs_pnp"]["mean_mm"].get<double>() > 0);
  }
  CHECK(daemon.stop(SIGTERM) == 0);
}

TEST_CASE("Dry run: the robot E-stopped or disconnected mid-move aborts the move, and the job resumes", "[e2e]") {
  thermocell::test::TempDir dir;
  // The KRC's moves are counted from 1: field 1's, field 2's (E-stop halfway),
  // field 2's again after the resume (the EKI link drops halfway), and once more.
  Daemon daemon(dir, "robot:\n  faults: {estop_in_move: 2, disconnect_in_move: 3}\n");
  daemon.start();
  const std::string id = start_job(daemon);
  REQUIRE(daemon.reach("Aborted", 30000ms));
  CHECK_THAT(daemon.status()["stop_reason"].get<std::string>(), Catch::StartsWith("robot"));
  CHECK(lamps_dark(daemon));
  CHECK(daemon.job(id)["fields_complete"] == json::array({1}));

  REQUIRE(daemon.ask({{"command", "simulate"}, {"fault", "robot_estop"}, {"on", false}})["ok"] == true);
  const auto resume_after_clear = [&] {
    REQUIRE(daemon.ask({{"command", "clear"}})["ok"] == true);
    REQUIRE(daemon.reach("Stopped", 20000ms));
    press_reset(daemon);
    REQUIRE(daemon.reach("Idle", 30000ms));
    REQUIRE(daemon.ask({{"command", "resume"}, {"job", id}})["ok"] == true);
  };
  resume_after_clear();
  REQUIRE(daemon.reach("Aborted", 30000ms));
  CHECK_THAT(daemon.status()["stop_reason"].get<std::string>(), Catch::StartsWith("robot"));
  CHECK(daemon.job(id)["fields_complete"] == json::array({1}));

  resume_after_clear();
  REQUIRE(daemon.reach("Complete", 60000ms));
  check_report(daemon, daemon.job(id));
  CHECK(daemon.stop(SIGTERM) == 0);
}

namespace {

// Everything a hostile host on the plant network can do to the PLC port, over and
// over until `stop`: connections reset at once; strangers (127.0.0.9 is not in the
// allow-list) sending garbage; from the allowed address a request trickled a byte
// every 400 ms, a frame whose lengths lie, and a write of Abort whose quantity and
// byte count disagree (which must change nothing).
void storm_plc_port(std::uint16_t port, const std::atomic<bool>& stop, std::atomic<int>& rounds) {
  using namespace thermocell::test;
  const std::string garbage = "\xff\xfe\x00\x00\xff\xffGET / HTTP/1.0\r\n\r\n";
  const std::uint8_t lying_length[8] = {0, 9, 0, 0, 0xFF, 0xFF, 1, 3};
  const std::uint8_t bad_abort[15] = {0, 7, 0, 0, 0, 9, 0xFF, 0x10, 0, 1, 0, 2, 2, 0, 8};
  const std::uint8_t read_request[12] = {0, 1, 0, 0, 0, 6, 0xFF, 3, 0, 100, 0, 1};
  int trickler = -1;
  std::size_t trickled = 0;
  while (!stop) {
    try {
      reset_storm(port, 10);
      for (int i = 0; i < 3; ++i) {
        const int stranger = tcp_connect(port, "127.0.0.9", 200);
        ::send(stranger, garbage.data(), garbage.size(), MSG_NOSIGNAL);
        reset_close(stranger);
      }
      for (const auto& [bytes, size] : {std::pair<const std::uint8_t*, std::size_t>{lying_length, sizeof lying_length},
                                        std::pair<const std::uint8_t*, std::size_t>{bad_abort, sizeof bad_abort}}) {
        const int liar = tcp_connect(port, nullptr, 200);
        ::send(liar, bytes, size, MSG_NOSIGNAL);
        char answer[64];
        ::recv(liar, answer, sizeof answer, 0);
        ::close(liar);
      }
      if (trickler < 0) {
        trickler = tcp_connect(port, nullptr, 10);
        trickled = 0;
      }
      if (::send(trickler, read_request + trickled % sizeof read_request, 1, MSG_NOSIGNAL) != 1) {
        ::close(trickler);
        trickler = -1;
      }
      ++trickled;
    } catch (const std::exception&) {
      // A refused connect under load: the next round tries again.
    }
    ++rounds;
    std::this_thread::sleep_for(400ms);
  }
  if (trickler >= 0) ::close(trickler);
}

}  // namespace

TEST_CASE("Dry run: a job under a storm of hostile PLC-port clients and operator lines completes with the same report", "[e2e][hostile]") {
  thermocell::test::TempDir dir;
  Daemon daemon(dir);
  daemon.start();
  const std::string id = start_job(daemon);
  std::atomic<bool> stop{false};
  std::atomic<int> rounds{0};
  std::thread storm([&] { storm_plc_port(15121, stop, rounds); });
  // The operator socket meanwhile: invalid UTF-8, alone and inside a string, and a
  // line over the 64 KiB limit; each refused, and status answers after each.
  const std::string socket = (dir.path() / "ctl.sock").string();
  for (const std::string& bad : {std::string("\xff\n"), std::string("{\"command\": \"st\xc3\x28tus\"}\n"),
                                 std::string(70 * 1024, 'x') + "\n"}) {
    const int fd = thermocell::test::unix_connect(socket);
    ::send(fd, bad.data(), bad.size(), MSG_NOSIGNAL);
    bool closed = false;
    const std::string answer = thermocell::test::read_until_closed(fd, closed);
    ::close(fd);
    CHECK_THAT(answer, Catch::Contains("\"ok\":false"));
    CHECK(daemon.status()["state"].is_string());
  }
  const bool complete = daemon.reach("Complete", 120000ms);
  stop = true;
  storm.join();
  REQUIRE(complete);
  CHECK(rounds > 5);
  const json job = daemon.job(id);
  check_report(daemon, job);
  const json s = daemon.status();
  CHECK(s["plc_heartbeat_stale"] == false);
  CHECK(s["stop_reason"] == "");
  CHECK(lamps_dark(daemon));
  CHECK(daemon.stop(SIGTERM) == 0);
}
