#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include "config/load.hpp"
#include "core/error.hpp"

// A plan file: the YAML reader and the plan's key tables. Only ConfigError may
// come out (yaml-cpp's own exceptions must be turned into it).
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::filesystem::path file =
      std::filesystem::temp_directory_path() / ("thermocell-fuzz-plan-" + std::to_string(::getpid()) + ".yaml");
  {
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  try {
    thermocell::config::load_plan(file);
  } catch (const thermocell::ConfigError&) {
  }
  return 0;
}
