#include "controller/daemon.hpp"

#include <CLI/CLI.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>

#include <csignal>
#include <iostream>

#include "config/error.hpp"
#include "config/load.hpp"
#include "config/logging.hpp"
#include "controller/exit_codes.hpp"
#include "controller/systemd_notify.hpp"
#include "controller/version.hpp"

namespace thermocell::controller {

int run_daemon(int argc, char** argv) {
  CLI::App app{"thermocelld: controller of a robot-based lock-in thermography cell"};
  std::string config_file;
  bool check_only = false;
  app.add_option("--config", config_file, "cell configuration (YAML), e.g. config/cells/demo.yaml")
      ->check(CLI::ExistingFile);
  app.add_flag("--check-config", check_only,
               "validate the configuration, print it resolved (paths, defaults, thermal depths) and exit");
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

  boost::asio::io_context io;
  SystemdNotifier systemd(io);
  boost::asio::signal_set signals(io, SIGINT, SIGTERM);
  int exit_status = exit_code::kOk;
  signals.async_wait([&](const boost::system::error_code& ec, int signal_number) {
    if (ec) return;
    log->info("received {}, shutting down", signal_number == SIGINT ? "SIGINT" : "SIGTERM");
    systemd.stopping();
    io.stop();
  });
  // The sequencer and the device drivers are not composed yet (issues 6-9): the
  // daemon only holds its configuration and waits to be stopped, and says so.
  log->warn("no sequencer is composed into this version: the daemon runs idle until SIGINT/SIGTERM");
  systemd.ready("idle: configuration " + cell.name + " loaded, no sequencer composed");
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
  log->info("stopped");
  logging::shutdown();
  return exit_status;
}

}  // namespace thermocell::controller
