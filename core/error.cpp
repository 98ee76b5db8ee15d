#include "core/error.hpp"

namespace thermocell {
namespace {

std::string format_config_error(const std::filesystem::path& file, int line, int column,
                                const std::string& key, const std::string& problem) {
  std::string where = file.string();
  if (line > 0) where += ":" + std::to_string(line) + ":" + std::to_string(column);
  return where + ": " + (key.empty() ? "" : key + ": ") + problem;
}

}  // namespace

ConfigError::ConfigError(std::filesystem::path file, int line, int column, std::string key,
                         std::string problem)
    : Error(format_config_error(file, line, column, key, problem)),
      file_(std::move(file)),
      line_(line),
      column_(column),
      key_(std::move(key)),
      problem_(std::move(problem)) {}

}  // namespace thermocell
