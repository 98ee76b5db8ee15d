#include "controller/daemon.hpp"

#include <CLI/CLI.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>

#include <boost/asio/steady_timer.hpp>

#include <csignal>
#include <iostream>
#include <memory>
#include <optional>

#include "core/asio_clock.hpp"
#include "core/clock.hpp"
#include "core/error.hpp"
#include "config/load.hpp"
#include "core/logging.hpp"
#include "controller/cell_controller.hpp"
#include "controller/cell_runtime.hpp"
#include "controller/exit_codes.hpp"
#include "controller/operator_socket.hpp"
#include "controller/systemd_notify.hpp"
#include "controller/version.hpp"

namespace thermocell::controller {

int run_daemon(int argc, char** argv) {
  CLI::App app{"thermocelld: controller of a robot-based lock-in thermography cell"};
  std::string config_file;
  std::filesystem::path socket_file = "/run/thermocell/thermocelld.sock";
  bool check_only = false;
  app.add_option("--config", config_file, "cell configuration (YAML), e.g. config/cells/demo.yaml")
      ->check(CLI::ExistingFile);
  app.add_flag("--check-config", check_only,
               "validate the configuration, print it resolved (paths, defaults, thermal depths) and exit");
  app.add_option("--socket", socket_file, "operator socket (Unix, mode 0660) for thermocellctl")
      ->capture_default_str();
  app.set_version_flag("--version", std::string("thermocelld ") + kVersion);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? exit_code::kOk : exit_code::kUsage;
  }
  if (config_file.empty()) {
    std::cerr << "thermocelld: --config FILE is required (try config/cells/demo.yaml)\n";
    return exit_code::kUsage;
  }

  config::CellConfig cell;
  try {
    cell = config::load_cell(config_file);
  } catch (const ConfigError& e) {
    std::cerr << "thermocelld: invalid configuration: " << e.what() << "\n";
    return exit_code::kConfig;
  }
  if (check_only) {
    std::cout << config::describe(cell);
    std::cerr << "thermocelld: configuration " << config_file << " is valid\n";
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

  const double scale = cell.clock.scale;
  std::unique_ptr<Clock> clock;
  if (cell.clock.kind == config::ClockConfig::Kind::Scaled) {
    clock = std::make_unique<ScaledClock>(scale);
  } else {
    clock = std::make_unique<SteadyClock>();
  }
  const ClockBinding binding(*clock);
  if (scale != 1) log->warn("the clock runs {}x faster than real time (a dry run)", scale);

  boost::asio::io_context io;
  SystemdNotifier systemd(io);
  int exit_status = exit_code::kOk;
  {
    CellRuntime runtime(io, cell, *clock);
    std::optional<CellController> controller;
    std::optional<OperatorSocket> operator_socket;
    try {
      runtime.start();
      controller.emplace(io, cell, runtime, *clock);
      operator_socket.emplace(io, socket_file, [&](const nlohmann::json& request) { return controller->handle(request); });
    } catch (const std::exception& e) {
      log->critical("cannot set up the cell: {}; exiting with every device untouched or off", e.what());
      logging::shutdown();
      return exit_code::kUnavailable;
    }
    log->info("operator socket {}; waiting for the PLC or thermocellctl (state {})", socket_file.string(),
              to_string(controller->state()));

    // SIGINT/SIGTERM: a running job is aborted (lamps off, projector blank, robot
    // stopped) and the loop ends once Aborted, or after 10 s of real time whatever
    // the devices answer. The job stays resumable.
    boost::asio::signal_set signals(io, SIGINT, SIGTERM);
    boost::asio::steady_timer shutdown_timer(io);
    const auto finish = [&] {
      operator_socket.reset();
      io.stop();
    };
    signals.async_wait([&](const boost::system::error_code& ec, int signal_number) {
      if (ec) return;
      log->info("received {}, shutting down", signal_number == SIGINT ? "SIGINT" : "SIGTERM");
      systemd.stopping();
      const PackMlState state = controller->state();
      if (state == PackMlState::Stopped || state == PackMlState::Idle || state == PackMlState::Aborted ||
          state == PackMlState::Complete) {
        finish();
        return;
      }
      log->warn("a job is running ({}): aborting it first; it stays resumable", to_string(state));
      controller->handle({{"command", "abort"}});
      auto poll = std::make_shared<std::function<void(int)>>();
      *poll = [&, poll](int left) {
        if (controller->state() == PackMlState::Aborted || left == 0) {
          if (left == 0) log->error("the cell did not reach Aborted within 10 s; exiting anyway");
          finish();
          *poll = nullptr;
          return;
        }
        shutdown_timer.expires_after(std::chrono::milliseconds(50));
        shutdown_timer.async_wait([poll, left](const boost::system::error_code& e) {
          if (!e && *poll) (*poll)(left - 1);
        });
      };
      (*poll)(200);
    });

    systemd.ready("ready: cell " + cell.name + ", state " + std::string(to_string(controller->state())));
    systemd.start_watchdog();
    if (systemd.watchdog_interval().count() > 0) {
      log->info("feeding the systemd watchdog every {} ms", systemd.watchdog_interval().count() / 2000);
    }
    try {
      io.run();
    } catch (const std::exception& e) {
      log->critical("event loop failed: {}; exiting", e.what());
      exit_status = exit_code::kSoftware;
    }
  }
  log->info("stopped");
  logging::shutdown();
  return exit_status;
}

}  // namespace thermocell::controller
