#pragma once

namespace thermocell::controller {

// thermocelld's whole life: parse the command line, load and check the
// configuration, run until SIGINT/SIGTERM. Returns an exit code (exit_codes.hpp).
int run_daemon(int argc, char** argv);

}  // namespace thermocell::controller
