#include "core/logging.hpp"

#include <spdlog/async.h>
#include <spdlog/sinks/rotating_file_sink.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <mutex>

#include "core/error.hpp"

namespace thermocell::logging {
namespace {

// 8192 queued messages at most; a full queue blocks the caller rather than
// dropping lines, since a lost line about a fault is worse than a short stall
// (and no real-time thread logs).
constexpr std::size_t kQueueSize = 8192;

struct State {
  std::mutex mutex;
  std::vector<spdlog::sink_ptr> sinks;
  bool asynchronous = false;
  spdlog::level::level_enum level = spdlog::level::info;
  std::map<std::string, spdlog::level::level_enum> per_component;
};

State& state() {
  static State s;
  return s;
}

std::optional<spdlog::level::level_enum> level_from_name(std::string_view name) {
  static const std::map<std::string_view, spdlog::level::level_enum> kNames = {
      {"trace", spdlog::level::trace}, {"debug", spdlog::level::debug},       {"info", spdlog::level::info},
      {"warn", spdlog::level::warn},   {"error", spdlog::level::err},         {"critical", spdlog::level::critical},
      {"off", spdlog::level::off}};
  const auto it = kNames.find(name);
  if (it == kNames.end()) return std::nullopt;
  return it->second;
}

std::shared_ptr<spdlog::logger> make_logger(State& s, const std::string& name) {
  std::shared_ptr<spdlog::logger> logger;
  if (s.asynchronous) {
    logger = std::make_shared<spdlog::async_logger>(name, s.sinks.begin(), s.sinks.end(), spdlog::thread_pool(),
                                                    spdlog::async_overflow_policy::block);
  } else {
    logger = std::make_shared<spdlog::logger>(name, s.sinks.begin(), s.sinks.end());
  }
  const auto it = s.per_component.find(name);
  logger->set_level(it != s.per_component.end() ? it->second : s.level);
  logger->flush_on(spdlog::level::warn);
  return logger;
}

// Builds every component's logger anew on the current sinks.
void rebuild(State& s) {
  spdlog::drop_all();
  for (const auto& name : components()) spdlog::register_logger(make_logger(s, name));
}

}  // namespace

const std::vector<std::string>& components() {
  static const std::vector<std::string> kComponents = {"controller", "sequencer", "config", "robot",
                                                       "rsi",        "lamps",     "projector", "camera",
                                                       "plc",        "recon",     "sim",       "storage"};
  return kComponents;
}

LevelSpec parse_level_spec(std::string_view text, std::string_view origin) {
  LevelSpec spec;
  const auto fail = [&](std::string_view item, const std::string& why) {
    throw Error(std::string(origin) + ": '" + std::string(item) + "': " + why +
                " (expected LEVEL or COMPONENT=LEVEL, comma-separated; levels trace, debug, info, warn, error, "
                "critical, off)");
  };
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t end = std::min(text.find(',', start), text.size());
    const std::string_view item = text.substr(start, end - start);
    start = end + 1;
    if (item.empty()) {
      if (end == text.size()) break;
      fail(item, "empty entry");
    }
    const std::size_t eq = item.find('=');
    const std::string_view level_name = eq == std::string_view::npos ? item : item.substr(eq + 1);
    const auto level = level_from_name(level_name);
    if (!level) fail(item, "unknown level '" + std::string(level_name) + "'");
    if (eq == std::string_view::npos) {
      spec.all = *level;
    } else {
      const std::string component(item.substr(0, eq));
      const auto& known = components();
      if (std::find(known.begin(), known.end(), component) == known.end()) {
        fail(item, "unknown component '" + component + "'");
      }
      spec.per_component[component] = *level;
    }
  }
  return spec;
}

void setup(const Settings& config) {
  State& s = state();
  std::lock_guard lock(s.mutex);
  s.level = config.level;
  s.per_component.clear();
  if (const char* env = std::getenv(kLevelEnvironmentVariable); env != nullptr && *env != '\0') {
    const LevelSpec spec = parse_level_spec(env, kLevelEnvironmentVariable);
    if (spec.all) s.level = *spec.all;
    s.per_component = spec.per_component;
  }
  s.sinks.clear();
  s.sinks.push_back(std::make_shared<spdlog::sinks::stderr_color_sink_mt>());
  if (!config.file.empty()) {
    s.sinks.push_back(std::make_shared<spdlog::sinks::rotating_file_sink_mt>(
        config.file.string(), static_cast<std::size_t>(config.max_file_mb) * 1024 * 1024,
        static_cast<std::size_t>(config.max_files)));
  }
  if (!s.asynchronous) {
    spdlog::init_thread_pool(kQueueSize, 1);
    // Warnings are flushed at once; everything else within a second, so that the
    // file a maintenance engineer reads (or a test quotes) is never far behind.
    spdlog::flush_every(std::chrono::seconds(1));
    s.asynchronous = true;
  }
  rebuild(s);
}

void setup_with_sink(std::shared_ptr<spdlog::sinks::sink> sink, spdlog::level::level_enum level) {
  State& s = state();
  std::lock_guard lock(s.mutex);
  s.level = level;
  s.per_component.clear();
  s.sinks = {std::move(sink)};
  s.asynchronous = false;
  rebuild(s);
}

std::shared_ptr<spdlog::logger> get(std::string_view component) {
  const std::string name(component);
  if (auto logger = spdlog::get(name)) return logger;
  State& s = state();
  std::lock_guard lock(s.mutex);
  if (auto logger = spdlog::get(name)) return logger;
  if (s.sinks.empty()) s.sinks.push_back(std::make_shared<spdlog::sinks::stderr_color_sink_mt>());
  auto logger = make_logger(s, name);
  spdlog::register_logger(logger);
  return logger;
}

void shutdown() {
  State& s = state();
  std::lock_guard lock(s.mutex);
  spdlog::shutdown();
  s.asynchronous = false;
  s.sinks.clear();
}

}  // namespace thermocell::logging
