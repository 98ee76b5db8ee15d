// thermocell-sim: the device simulators from the command line, for integrators
// and for poking a running daemon.
//   thermocell-sim plc reset|start|resume|stop|hold|unhold|abort|clear|status --port P [--host H] [--plan N]
//   thermocell-sim lamps --map config/lamps/thyristor-setpoint.yaml --port P [--host H] [--record FILE]
//                        (until Ctrl-C; FILE gets a JSON line whenever the power changes)
//   thermocell-sim robot --cell config/cells/demo.yaml   (the cell's robot link and scene, until Ctrl-C)
//   thermocell-sim grade --scene SCENE.yaml --report JOB/report.json [--json-lines]
//                        (the report graded against the scene's truth, from the two files)
// Exit codes: 0 done (a command acknowledged and accepted), 2 bad input or no
// connection, 3 a command refused or not acknowledged.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <atomic>
#include <cmath>
#include <csignal>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <thread>

#include "core/clock.hpp"
#include "config/load.hpp"
#include "reconstruction/geometry/frames.hpp"
#include "sim/lamps/lamp_simulator.hpp"
#include "sim/robot/robot_simulator.hpp"
#include "sim/plc/plc_simulator.hpp"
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

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : kBadInput;
  }
  if (plc->parsed()) return plc_command(action, host, port, plan, !no_door, !no_safety);
  if (robot->parsed()) return robot_command(cell_file);
  if (grade->parsed()) return grade_command(scene_file, report_file, json_lines);
  return lamps_command(map_file, host, port, record);
}
