// thermocell-bench NAME [--trials N]: one benchmark, JSON lines on stdout.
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
}

int main(int argc, char** argv) {
  const std::string map = std::string(THERMOCELL_SOURCE_DIR) + "/config/lamps/thyristor-setpoint.yaml";
  const std::map<std::string, std::function<int(int)>> benches = {
      {"pnp", thermocell::bench::run_pnp_bench},
      {"lockin", thermocell::bench::run_lockin_bench},
      {"spots", thermocell::bench::run_spots_bench},
      {"texture", thermocell::bench::run_texture_bench},
      {"modbus", [&map](int trials) { return thermocell::bench::run_modbus_bench(std::min(trials, 200), map); }},
  };
  CLI::App app{"thermocell-bench: benchmarks printing one JSON figure a line"};
  std::string name;
  int trials = 500;
  app.add_option("name", name, "benchmark: pnp, lockin, spots, texture, modbus, or all")->required();
  app.add_option("--trials", trials, "trials per configuration")->check(CLI::PositiveNumber);
  CLI11_PARSE(app, argc, argv);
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
