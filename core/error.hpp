#pragma once

#include <filesystem>
#include <stdexcept>
#include <string>

namespace thermocell {

// Root of every exception thermocell throws from `config` upward. The pure
// `reconstruction` layer depends on nothing of ours and reports bad arguments with
// std::invalid_argument; the daemon catches std::exception at its boundaries.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A configuration value that cannot be used. what() reads
// "FILE:LINE:COLUMN: KEY: PROBLEM", the form editors and CI logs link to.
class ConfigError : public Error {
 public:
  ConfigError(std::filesystem::path file, int line, int column, std::string key, std::string problem);

  const std::filesystem::path& file() const { return file_; }
  int line() const { return line_; }  // 1-based; 0 when the problem has no line (missing file)
  int column() const { return column_; }
  const std::string& key() const { return key_; }
  const std::string& problem() const { return problem_; }

 private:
  std::filesystem::path file_;
  int line_;
  int column_;
  std::string key_;
  std::string problem_;
};

}  // namespace thermocell
