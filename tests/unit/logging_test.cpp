#include <catch2/catch.hpp>

#include <spdlog/sinks/base_sink.h>

#include <cstdlib>
#include <mutex>

#include "core/error.hpp"
#include "core/logging.hpp"

namespace {

// Counts what reaches it, per level and per logger (spdlog tests/test_sink.h).
class CountingSink final : public spdlog::sinks::base_sink<std::mutex> {
 public:
  int count(spdlog::level::level_enum level) const { return counts_[level]; }
  std::string last_logger() const { return last_logger_; }
  std::string last_message() const { return last_message_; }

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    ++counts_[msg.level];
    last_logger_ = std::string(msg.logger_name.data(), msg.logger_name.size());
    last_message_ = std::string(msg.payload.data(), msg.payload.size());
  }
  void flush_() override {}

 private:
  int counts_[spdlog::level::n_levels] = {};
  std::string last_logger_;
  std::string last_message_;
};

}  // namespace

TEST_CASE("Level specs set all components or single ones, and reject typos", "[logging]") {
  using thermocell::logging::parse_level_spec;
  const auto all = parse_level_spec("warn", "TEST");
  REQUIRE(all.all.has_value());
  CHECK(*all.all == spdlog::level::warn);
  CHECK(all.per_component.empty());

  const auto mixed = parse_level_spec("info,robot=debug,rsi=trace", "TEST");
  CHECK(*mixed.all == spdlog::level::info);
  CHECK(mixed.per_component.at("robot") == spdlog::level::debug);
  CHECK(mixed.per_component.at("rsi") == spdlog::level::trace);

  CHECK_THROWS_WITH(parse_level_spec("robto=debug", "THERMOCELL_LOG_LEVEL"),
                    Catch::StartsWith("THERMOCELL_LOG_LEVEL: 'robto=debug': unknown component 'robto'"));
  CHECK_THROWS_WITH(parse_level_spec("loud", "X"), Catch::StartsWith("X: 'loud': unknown level 'loud'"));
  CHECK_THROWS_AS(parse_level_spec("info,,debug", "X"), thermocell::Error);
}

TEST_CASE("Each component logs through its own named logger at its level", "[logging]") {
  auto sink = std::make_shared<CountingSink>();
  thermocell::logging::setup_with_sink(sink, spdlog::level::info);
  auto robot = thermocell::logging::get("robot");
  robot->debug("not shown at info");
  robot->info("moving to field {}", 3);
  thermocell::logging::get("lamps")->warn("lamps off after fault");
  CHECK(sink->count(spdlog::level::debug) == 0);
  CHECK(sink->count(spdlog::level::info) == 1);
  CHECK(sink->count(spdlog::level::warn) == 1);
  CHECK(sink->last_logger() == "lamps");
  CHECK(sink->last_message() == "lamps off after fault");
  thermocell::logging::shutdown();
}

TEST_CASE("THERMOCELL_LOG_LEVEL overrides the configured level", "[logging]") {
  ::setenv(thermocell::logging::kLevelEnvironmentVariable, "error,camera=debug", 1);
  thermocell::logging::Settings config;
  config.level = spdlog::level::info;
  thermocell::logging::setup(config);
  CHECK(thermocell::logging::get("robot")->level() == spdlog::level::err);
  CHECK(thermocell::logging::get("camera")->level() == spdlog::level::debug);
  ::setenv(thermocell::logging::kLevelEnvironmentVariable, "noisy", 1);
  CHECK_THROWS_AS(thermocell::logging::setup(config), thermocell::Error);
  ::unsetenv(thermocell::logging::kLevelEnvironmentVariable);
  thermocell::logging::shutdown();
}
