// thermocell-sim: the device simulators from the command line, for integrators
// and for poking a running daemon.
//   thermocell-sim plc reset|start|stop|hold|unhold|abort|clear|status --port P [--host H] [--plan N]
//   thermocell-sim lamps --map config/lamps/thyristor-setpoint.yaml --port P [--host H]   (until Ctrl-C)
// Exit codes: 0 done (a command acknowledged and accepted), 2 bad input or no
// connection, 3 a command refused or not acknowledged.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <csignal>
#include <iostream>
#include <map>

#include "config/clock.hpp"
#include "config/load.hpp"
#include "sim/lamps/lamp_simulator.hpp"
#include "sim/plc/plc_simulator.hpp"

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
      {"clear", PackMlCommand::Clear}};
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

int lamps_command(const std::string& map_file, const std::string& host, int port) {
  try {
    const thermocell::SteadyClock clock;
    thermocell::sim::LampSimulator lamps(thermocell::config::load_lamp_registers(map_file), host,
                                         static_cast<std::uint16_t>(port), clock);
    sigset_t signals;
    sigemptyset(&signals);
    sigaddset(&signals, SIGINT);
    sigaddset(&signals, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &signals, nullptr);  // before the server thread starts, so it inherits the mask
    lamps.start();
    std::cerr << "thermocell-sim lamps: serving " << map_file << " on " << host << ":" << lamps.port()
              << "; Ctrl-C ends it\n";
    int received = 0;
    sigwait(&signals, &received);
    std::cerr << "thermocell-sim lamps: " << lamps.telegrams() << " telegrams, " << lamps.watchdog_trips()
              << " watchdog trips\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "thermocell-sim lamps: " << e.what() << "\n";
    return kBadInput;
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"thermocell-sim: device simulators speaking the real protocols"};
  app.require_subcommand(1);
  std::string host = "127.0.0.1";
  int port = 0;

  CLI::App* plc = app.add_subcommand("plc", "play the cell PLC against thermocell's Modbus server");
  std::string action;
  int plan = 0;
  bool no_door = false, no_safety = false;
  plc->add_option("action", action, "reset, start, stop, hold, unhold, abort, clear or status")
      ->required()
      ->check(CLI::IsMember({"reset", "start", "stop", "hold", "unhold", "abort", "clear", "status"}));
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

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : kBadInput;
  }
  if (plc->parsed()) return plc_command(action, host, port, plan, !no_door, !no_safety);
  return lamps_command(map_file, host, port);
}
