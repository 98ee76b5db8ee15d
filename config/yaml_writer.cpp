#include "config/yaml_writer.hpp"

#include <cmath>
#include <fstream>

#include "core/error.hpp"

namespace thermocell::config {

void write_yaml_atomically(const std::filesystem::path& file, const YAML::Emitter& out) {
  if (!out.good()) throw Error("cannot write " + file.string() + ": " + out.GetLastError());
  const std::filesystem::path temporary = file.string() + ".tmp";
  {
    std::ofstream stream(temporary, std::ios::trunc);
    stream << out.c_str() << "\n";
    stream.flush();
    if (!stream) throw Error("cannot write " + temporary.string());
  }
  std::error_code ec;
  std::filesystem::rename(temporary, file, ec);
  if (ec) throw Error("cannot rename " + temporary.string() + " to " + file.string() + ": " + ec.message());
}

double round_to(double value, double step) {
  return std::round(value / step) * step + 0.0;  // + 0.0 turns -0 into 0
}

}  // namespace thermocell::config
