#include "config/standard.hpp"

#include <algorithm>

#include "config/keys.hpp"
#include "config/yaml_reader.hpp"

namespace thermocell::config {

double StandardTolerances::depth_bound_mm(double depth) const {
  return std::max(depth_mm, depth_pct / 100 * depth);
}

StandardCertificate load_standard(const std::filesystem::path& file) {
  StandardCertificate c;
  c.file = std::filesystem::absolute(file).lexically_normal();
  c = read_file(file, standard_keys(), std::move(c));
  c.check();
  return c;
}

}  // namespace thermocell::config
