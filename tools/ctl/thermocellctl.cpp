// thermocellctl: the operator's command line to a running thermocelld, over its
// Unix socket (one JSON line each way).
//   thermocellctl status | reset | start PLAN | stop | hold | unhold | abort | clear
//   thermocellctl jobs | job ID | resume ID
//   thermocellctl wait STATE[,STATE...] [--timeout S]   until the cell is in one of them
// The socket is --socket, else $THERMOCELL_SOCKET, else /run/thermocell/thermocelld.sock.
// Exit codes: 0 done, 2 no daemon or bad usage, 3 the daemon refused (its reason on stderr),
// 4 wait timed out or the cell ended in another final state.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <boost/asio/local/stream_protocol.hpp>
#include <boost/asio/read_until.hpp>
#include <boost/asio/streambuf.hpp>
#include <boost/asio/write.hpp>

#include <chrono>
#include <cstdlib>
#include <iostream>
#include <set>
#include <sstream>
#include <thread>

namespace {

using nlohmann::json;
constexpr int kNoDaemon = 2;
constexpr int kRefused = 3;
constexpr int kWaitFailed = 4;

class Connection {
 public:
  explicit Connection(const std::string& path) : socket_(io_) {
    try {
      socket_.connect(boost::asio::local::stream_protocol::endpoint(path));
    } catch (const boost::system::system_error& e) {
      throw std::runtime_error("cannot connect to thermocelld at " + path + ": " + e.code().message() +
                               " (is the daemon running? --socket or THERMOCELL_SOCKET name another socket)");
    }
  }
  json ask(const json& request) {
    boost::asio::write(socket_, boost::asio::buffer(request.dump() + "\n"));
    boost::asio::read_until(socket_, input_, '\n');
    std::istream in(&input_);
    std::string line;
    std::getline(in, line);
    return json::parse(line);
  }

 private:
  boost::asio::io_context io_;
  boost::asio::local::stream_protocol::socket socket_;
  boost::asio::streambuf input_;
};

// Final states: a wait for something else ends when one of these is reached instead.
const std::set<std::string> kFinal = {"Complete", "Aborted", "Stopped"};

int wait_for(Connection& c, const std::string& states_text, double timeout_s) {
  std::set<std::string> wanted;
  std::stringstream list(states_text);
  for (std::string s; std::getline(list, s, ',');) wanted.insert(s);
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  std::string last;
  while (std::chrono::steady_clock::now() < end) {
    const json status = c.ask({{"command", "status"}})["status"];
    const std::string state = status["state"].get<std::string>();
    if (state != last) {
      std::cerr << "thermocellctl: " << state
                << (status["fields_total"].get<int>() > 0 ? " (" + std::to_string(status["fields_done"].get<int>()) + "/" +
                                                                std::to_string(status["fields_total"].get<int>()) + " fields)"
                                                          : std::string())
                << "\n";
      last = state;
    }
    if (wanted.count(state) != 0) {
      std::cout << status.dump(2) << "\n";
      return 0;
    }
    if (kFinal.count(state) != 0 && state != "Stopped") {
      std::cout << status.dump(2) << "\n";
      std::cerr << "thermocellctl: the cell ended in " << state
                << (status["stop_reason"].get<std::string>().empty() ? "" : ": " + status["stop_reason"].get<std::string>()) << "\n";
      return kWaitFailed;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  std::cerr << "thermocellctl: not in " << states_text << " after " << timeout_s << " s (last " << last << ")\n";
  return kWaitFailed;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"thermocellctl: command a running thermocelld"};
  std::string socket_path = std::getenv("THERMOCELL_SOCKET") != nullptr ? std::getenv("THERMOCELL_SOCKET")
                                                                         : "/run/thermocell/thermocelld.sock";
  app.add_option("--socket", socket_path, "thermocelld's operator socket")->capture_default_str();
  app.require_subcommand(1);
  for (const char* name : {"status", "reset", "stop", "hold", "unhold", "abort", "clear", "jobs"}) {
    app.add_subcommand(name, std::string("send ") + name);
  }
  std::string plan, job_id, states;
  double timeout_s = 600;
  app.add_subcommand("start", "start a new job of PLAN (its number in the cell file, its name or a plan file)")
      ->add_option("PLAN", plan)
      ->required();
  app.add_subcommand("resume", "continue job ID with the fields not yet complete")->add_option("ID", job_id)->required();
  app.add_subcommand("job", "one job's summary and report")->add_option("ID", job_id)->required();
  CLI::App* wait = app.add_subcommand("wait", "wait until the cell is in one of STATES (comma-separated)");
  wait->add_option("STATES", states)->required();
  wait->add_option("--timeout", timeout_s, "seconds")->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kNoDaemon;
  }
  const std::string command = app.get_subcommands().front()->get_name();
  try {
    Connection c(socket_path);
    if (command == "wait") return wait_for(c, states, timeout_s);
    json request = {{"command", command}};
    if (command == "start") request["plan"] = plan;
    if (command == "resume" || command == "job") request["job"] = job_id;
    const json answer = c.ask(request);
    std::cout << answer.dump(2) << "\n";
    if (!answer.value("ok", false)) {
      std::cerr << "thermocellctl: " << command << " refused: " << answer.value("error", "") << "\n";
      return kRefused;
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "thermocellctl: " << e.what() << "\n";
    return kNoDaemon;
  }
}
