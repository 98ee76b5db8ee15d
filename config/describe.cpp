#include <yaml-cpp/yaml.h>

#include "config/keys.hpp"
#include "config/load.hpp"

namespace thermocell::config {

std::string describe(const CellConfig& cell) {
  YAML::Node node(YAML::NodeType::Map);
  node["file"] = cell.file.string();
  for (const auto& entry : to_yaml(cell_keys(), cell)) node[entry.first] = entry.second;
  YAML::Emitter out;
  out << node;
  return std::string(out.c_str()) + "\n";
}

}  // namespace thermocell::config
