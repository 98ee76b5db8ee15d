#include "controller/daemon.hpp"

#include <CLI/CLI.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>
#include <boost/asio/steady_timer.hpp>

#include <csignal>
#include <deque>
#include <iostream>
#include <memory>
#include <optional>
#include <variant>

#include "core/asio_clock.hpp"
#include "core/clock.hpp"
#include "core/error.hpp"
#include "config/load.hpp"
#include "config/reach_check.hpp"
#include "core/logging.hpp"
#include "controller/cell_controller.hpp"
#include "controller/cell_runtime.hpp"
#include "controller/exit_codes.hpp"
#include "controller/instance_lock.hpp"
#include "controller/operator_socket.hpp"
#include "controller/systemd_notify.hpp"
#include "controller/web_server.hpp"
#include "controller/version.hpp"

namespace thermocell::controller {
namespace {

struct Options {
  std::string config_file;
  std::filesystem::path socket_file = "/run/thermocell/thermocelld.sock";
  bool check_only = false;
};

// The options, or the exit code when the command line ends the run (--help, --version, an error).
std::variant<Options, int> parse_command_line(int argc, char** argv) {
  CLI::App app{"thermocelld: controller of a robot-based lock-in thermography cell"};
  Options o;
  app.add_option("--config", o.config_file, "cell configuration (YAML), e.g. config/cells/demo.yaml")
      ->check(CLI::ExistingFile);
  app.add_flag("--check-config", o.check_only,
               "validate the configuration, print it resolved (paths, defaults, thermal depths) and exit");
  app.add_option("--socket", o.socket_file, "operator socket (Unix, mode 0660) for thermocellctl")
      ->capture_default_str();
  app.set_version_flag("--version", std::string("thermocelld ") + kVersion);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? exit_code::kOk : exit_code::kUsage;
  }
  if (o.config_file.empty()) {
    std::cerr << "thermocelld: --config FILE is required (try config/cells/demo.yaml)\n";
    return exit_code::kUsage;
  }
  return o;
}

// SIGINT/SIGTERM: a running job is aborted (lamps off, projector blank, robot
// stopped) and `finish` runs once Aborted, or after 10 s of real time whatever the
// devices answer. The job stays resumable.
void on_signal(boost::asio::signal_set& signals, boost::asio::steady_timer& timer,
               CellController& controller, SystemdNotifier& systemd, std::function<void()> finish) {
  signals.async_wait([&timer, &controller, &systemd, finish](const boost::system::error_code& ec, int signal_number) {
    if (ec) return;
    const auto log = logging::get("controller");
    log->info("received {}, shutting down", signal_number == SIGINT ? "SIGINT" : "SIGTERM");
    systemd.stopping();
    const PackMlState state = controller.state();
    if (state == PackMlState::Stopped || state == PackMlState::Idle || state == PackMlState::Aborted ||
        state == PackMlState::Complete) {
      finish();
      return;
    }
    log->warn("a job is running ({}): aborting it first; it stays resumable", to_string(state));
    controller.handle({{"command", "abort"}});
    auto poll = std::make_shared<std::function<void(int)>>();
    *poll = [&timer, &controller, finish, poll](int left) {
      if (controller.state() == PackMlState::Aborted || left == 0) {
        if (left == 0) logging::get("controller")->error("the cell did not reach Aborted within 10 s; exiting anyway");
        finish();
        *poll = nullptr;
        return;
      }
      timer.expires_after(std::chrono::milliseconds(50));
      timer.async_wait([poll, left](const boost::system::error_code& e) {
        if (!e && *poll) (*poll)(left - 1);
      });
    };
    (*poll)(200);
  });
}

// The status for the live page, 4 times a second, and the job list when the job's
// progress changed (state, fields done, report written) and once more a second
// later, when the journal has caught up: composed here on the loop, read by the web
// server's thread.
void post_to_board(boost::asio::steady_timer& timer, CellController& controller, const CellRuntime& runtime, const WebServer& web,
                   WebBoard& board, std::string listed = {}, int relist_in = 0) {
  nlohmann::json status = controller.status();
  const std::string progress = status.value("state", "") + "/" + std::to_string(status.value("fields_done", 0)) + "/" +
                               status.value("job", "") + "/" + (status.contains("report") ? "report" : "");
  status["devices"] = runtime.statistics();
  status["web"] = web.statistics();
  // Bytes that are not UTF-8 (a device's message, a file name) become U+FFFD.
  board.status.set(std::make_shared<const std::string>(status.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace)));
  if (progress != listed) relist_in = 4;
  if (progress != listed || relist_in == 0) {
    board.jobs.set(std::make_shared<const std::string>(
        controller.handle({{"command", "jobs"}}).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace)));
  }
  timer.expires_after(WebServer::kPushInterval);
  timer.async_wait([&timer, &controller, &runtime, &web, &board, progress, relist_in](const boost::system::error_code& ec) {
    if (!ec) post_to_board(timer, controller, runtime, web, board, progress, relist_in - 1);
  });
}

// Every expected failure is a typed Fault handled where it happens; an exception
// out of a handler is a bug. It must not end the daemon with the lamps on: the job
// aborts with it as the stop reason (the devices are commanded safe before the
// journal records it) and the loop goes on. Ten within a minute: the cell is made
// safe, and the daemon exits. Returns the exit code.
int run_loop(boost::asio::io_context& io, CellController& controller) {
  const auto log = logging::get("controller");
  std::deque<std::chrono::steady_clock::time_point> failures;
  for (;;) {
    try {
      io.run();
      return exit_code::kOk;
    } catch (const std::exception& e) {
      log->critical("an event-loop handler failed: {}; aborting the job, the cell goes safe", e.what());
      const auto now = std::chrono::steady_clock::now();
      failures.push_back(now);
      while (now - failures.front() > std::chrono::minutes(1)) failures.pop_front();
      io.restart();
      try {
        controller.sequencer().fault({FaultSource::Sequencer, FaultStatus::InvalidState,
                                      std::string("internal error, please report: ") + e.what()});
      } catch (const std::exception& again) {
        log->critical("aborting failed too: {}", again.what());
      }
      if (failures.size() >= 10) {
        log->critical("{} handler failures within a minute: making the cell safe and exiting", failures.size());
        controller.handle({{"command", "abort"}});
        const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(5);
        while (controller.state() != PackMlState::Aborted && std::chrono::steady_clock::now() < end) {
          try {
            io.run_for(std::chrono::milliseconds(50));
          } catch (const std::exception& late) {
            log->critical("while making safe: {}", late.what());
          }
        }
        return exit_code::kSoftware;
      }
    }
  }
}

// The cell composed and served until a signal ends it; the exit code.
int serve(const config::CellConfig& cell, const Clock& clock, const std::filesystem::path& socket_file) {
  const auto log = logging::get("controller");
  boost::asio::io_context io;
  SystemdNotifier systemd(io);
  CellRuntime runtime(io, cell, clock);
  std::optional<CellController> controller;
  std::optional<OperatorSocket> operator_socket;
  WebBoard board;
  board.live_frame = [&runtime] { return runtime.live_frame(); };
  std::optional<WebServer> web;
  try {
    runtime.start();
    controller.emplace(io, cell, runtime, clock);
    operator_socket.emplace(io, socket_file, [&](const nlohmann::json& request) { return controller->handle(request); });
    if (cell.web) {
      controller->show_on(board);
      web.emplace(*cell.web, cell.storage.jobs_root, board);
    }
  } catch (const std::exception& e) {
    log->critical("cannot set up the cell: {}; exiting with every device untouched or off", e.what());
    return exit_code::kUnavailable;
  }
  // The signals are ours before the daemon says it waits: a SIGTERM sent on that
  // line must end it cleanly, not by the default action.
  boost::asio::steady_timer board_timer(io);
  boost::asio::signal_set signals(io, SIGINT, SIGTERM);
  boost::asio::steady_timer shutdown_timer(io);
  on_signal(signals, shutdown_timer, *controller, systemd, [&] {
    operator_socket.reset();
    board_timer.cancel();
    io.stop();
  });
  if (web) {
    log->info("live page on http://{}:{}/", cell.web->address, web->port());
    post_to_board(board_timer, *controller, runtime, *web, board);
  }
  log->info("operator socket {}; waiting for the PLC or thermocellctl (state {})", socket_file.string(),
            to_string(controller->state()));
  systemd.ready("ready: cell " + cell.name + ", state " + std::string(to_string(controller->state())));
  systemd.start_watchdog();
  if (systemd.watchdog_interval().count() > 0) {
    log->info("feeding the systemd watchdog every {} ms", systemd.watchdog_interval().count() / 2000);
  }
  return run_loop(io, *controller);
}

}  // namespace

int run_daemon(int argc, char** argv) {
  const auto parsed = parse_command_line(argc, argv);
  if (const int* code = std::get_if<int>(&parsed)) return *code;
  const Options& options = std::get<Options>(parsed);

  config::CellConfig cell;
  std::string reached;
  try {
    cell = config::load_cell(options.config_file);
    for (const auto& [projector, points] : config::check_projector_reach(cell)) {
      reached += (reached.empty() ? "" : ", ") + projector + " " + std::to_string(points);
    }
  } catch (const ConfigError& e) {
    std::cerr << "thermocelld: invalid configuration: " << e.what() << "\n";
    return exit_code::kConfig;
  } catch (const std::exception& e) {
    // What the readers did not foresee (a YAML library error of another kind).
    std::cerr << "thermocelld: invalid configuration: " << options.config_file << ": " << e.what() << "\n";
    return exit_code::kConfig;
  }
  if (options.check_only) {
    std::cout << config::describe(cell);
    std::cerr << "thermocelld: every reference point reached by its projector (points per projector: " << reached << ")\n";
    std::cerr << "thermocelld: configuration " << options.config_file << " is valid\n";
    return exit_code::kOk;
  }
  try {
    logging::setup(cell.logging);
  } catch (const Error& e) {
    std::cerr << "thermocelld: " << e.what() << "\n";
    return exit_code::kConfig;
  }
  const auto log = logging::get("controller");
  log->info("thermocelld {} starting with cell '{}' ({})", kVersion, cell.name, cell.file.string());
  std::optional<InstanceLock> instance;
  try {
    // Before any device, simulator or socket is touched.
    instance.emplace(std::vector<InstanceLock::Claim>{
        {options.socket_file.string() + ".lock", "the operator socket " + options.socket_file.string()},
        {cell.storage.jobs_root / ".thermocelld.lock", "the jobs root " + cell.storage.jobs_root.string()}});
  } catch (const Error& e) {
    log->critical("{}", e.what());
    return exit_code::kUnavailable;
  }

  std::unique_ptr<Clock> clock;
  if (cell.clock.kind == config::ClockConfig::Kind::Scaled) {
    clock = std::make_unique<ScaledClock>(cell.clock.scale);
  } else {
    clock = std::make_unique<SteadyClock>();
  }
  const ClockBinding binding(*clock);
  if (cell.clock.scale != 1) log->warn("the clock runs {}x faster than real time (a dry run)", cell.clock.scale);

  const int exit_status = serve(cell, *clock, options.socket_file);
  log->info("stopped");
  logging::shutdown();
  return exit_status;
}

}  // namespace thermocell::controller
