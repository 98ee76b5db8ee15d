#pragma once

#include <spdlog/common.h>
#include <spdlog/logger.h>

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <filesystem>

// One named spdlog logger per component, all asynchronous on one background thread,
// writing to stderr and, when configured, a rotating file. Nothing on a real-time
// path logs (the RSI loop counts instead).
namespace thermocell::logging {

// The `logging` section of the cell file (config/README.md).
struct Settings {
  spdlog::level::level_enum level = spdlog::level::info;
  std::filesystem::path file;  // empty: stderr only
  int max_file_mb = 20;
  int max_files = 5;
};

// The components that log; a level override naming anything else is a typo.
const std::vector<std::string>& components();

// "warn" sets every component; "info,robot=debug,rsi=trace" sets a default and
// single components. `origin` names where the text came from, for the error.
struct LevelSpec {
  std::optional<spdlog::level::level_enum> all;
  std::map<std::string, spdlog::level::level_enum> per_component;
};
LevelSpec parse_level_spec(std::string_view text, std::string_view origin);

inline constexpr const char* kLevelEnvironmentVariable = "THERMOCELL_LOG_LEVEL";

// Installs the sinks and levels from the cell configuration; THERMOCELL_LOG_LEVEL,
// when set, overrides the configured level. Replaces any earlier setup.
void setup(const Settings& config);
// Sends every component to `sink` alone, synchronously, at `level` (for tests).
void setup_with_sink(std::shared_ptr<spdlog::sinks::sink> sink, spdlog::level::level_enum level);

// The logger of one component (see components()); before setup() it writes to stderr.
std::shared_ptr<spdlog::logger> get(std::string_view component);

// For what a peer can repeat at will (a refused connection, a stranger's datagram):
// at most one message per interval. allow() says whether to log now; the number
// held back since the last message goes with it. One thread.
class Throttle {
 public:
  explicit Throttle(std::chrono::steady_clock::duration interval = std::chrono::seconds(10)) : interval_(interval) {}
  bool allow(std::uint64_t& held_back) {
    const auto now = std::chrono::steady_clock::now();
    if (logged_ && now - last_ < interval_) {
      ++held_;
      return false;
    }
    held_back = held_;
    held_ = 0;
    last_ = now;
    logged_ = true;
    return true;
  }

 private:
  std::chrono::steady_clock::duration interval_;
  std::chrono::steady_clock::time_point last_{};
  bool logged_ = false;
  std::uint64_t held_ = 0;
};

// Flushes and stops the background thread; call once before exit.
void shutdown();

}  // namespace thermocell::logging
