// thermocell-bench NAME [--trials N] [--cycles N] [--listen PORT [--robot ADDRESS]] [--cycle-ms 4|12]:
// one benchmark, JSON lines on stdout. A benchmark that meets a fault prints it
// and exits non-zero.
#include <CLI/CLI.hpp>

#include <functional>
#include <iostream>
#include <algorithm>
#include <map>

namespace thermocell::bench {
int run_pnp_bench(int trials);
int run_lockin_bench(int trials);
int run_spots_bench(int trials);
int run_texture_bench(int trials);
int run_modbus_bench(int trials, const std::string& map_file);
int run_rsi_bench(long cycles, int cycle_ms);
int run_rsi_listen(std::uint16_t port, long cycles, int cycle_ms, const std::string& robot);
int run_camera_bench(int trials, const std::string& source_dir);
int run_plan_bench(int trials);
int run_web_bench(int trials);
int run_depth_bench(int trials);
}

namespace {

using Benches = std::map<std::string, std::function<int(int)>>;

int run_named(const std::string& name, Benches& benches, int trials, long cycles, int cycle_ms, std::uint16_t listen,
        const std::string& robot) {
  if (name == "rsi" && listen != 0) return thermocell::bench::run_rsi_listen(listen, cycles, cycle_ms, robot);
  benches.emplace("rsi", [&](int) { return thermocell::bench::run_rsi_bench(cycles, cycle_ms); });
  if (name == "all") {
    int status = 0;
    for (const auto& [bench, run] : benches) status |= run(trials);
    return status;
  }
  const auto it = benches.find(name);
  if (it == benches.end()) {
    std::cerr << "thermocell-bench: unknown benchmark '" << name << "'; known:";
    for (const auto& [bench, run] : benches) std::cerr << " " << bench;
    std::cerr << " all\n";
    return 2;
  }
  return it->second(trials);
}

}  // namespace

int main(int argc, char** argv) {
  const std::string map = std::string(THERMOCELL_SOURCE_DIR) + "/config/lamps/thyristor-setpoint.yaml";
  Benches benches = {
      {"pnp", thermocell::bench::run_pnp_bench},
      {"lockin", thermocell::bench::run_lockin_bench},
      {"spots", thermocell::bench::run_spots_bench},
      {"texture", thermocell::bench::run_texture_bench},
      {"plan", thermocell::bench::run_plan_bench},
      {"web", thermocell::bench::run_web_bench},
      {"depth", thermocell::bench::run_depth_bench},
      {"modbus", [&map](int trials) { return thermocell::bench::run_modbus_bench(std::min(trials, 200), map); }},
      {"camera", [](int trials) { return thermocell::bench::run_camera_bench(trials, THERMOCELL_SOURCE_DIR); }},
  };
  CLI::App app{"thermocell-bench: benchmarks printing one JSON figure a line"};
  std::string name;
  int trials = 500;
  long cycles = 100'000;
  int cycle_ms = 4;
  std::uint16_t listen = 0;
  app.add_option("name", name, "benchmark: pnp, lockin, spots, texture, plan, depth, modbus, rsi, camera, web, or all")->required();
  app.add_option("--trials", trials, "trials per configuration")->check(CLI::PositiveNumber);
  app.add_option("--cycles", cycles, "rsi: RSI cycles to measure")->check(CLI::PositiveNumber);
  app.add_option("--cycle-ms", cycle_ms, "rsi: 4 (IPO_FAST) or 12 (IPO)")->check(CLI::IsMember({4, 12}));
  app.add_option("--listen", listen, "rsi: serve RSI on this UDP port to an external robot-side peer instead of the simulator");
  std::string robot;
  app.add_option("--robot", robot, "rsi --listen: the robot's IPv4 address, the one sender served (default: the first sender)");
  CLI11_PARSE(app, argc, argv);
  try {
    return run_named(name, benches, trials, cycles, cycle_ms, listen, robot);
  } catch (const std::exception& e) {
    std::cerr << "thermocell-bench " << name << ": " << e.what() << "\n";
    return 1;
  }
}
