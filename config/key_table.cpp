#include "config/key_table.hpp"

#include <cmath>

#include "core/error.hpp"

namespace thermocell::config {

std::string format_kuka(const Rigid3d& pose) {
  const KukaPose k = to_kuka(pose);
  return fmt::format("[{}, {}, {}, {}, {}, {}]", k.x_mm, k.y_mm, k.z_mm, k.a_deg, k.b_deg, k.c_deg);
}

YAML::Node yaml_kuka(const Rigid3d& pose) {
  const KukaPose k = to_kuka(pose);
  YAML::Node node(YAML::NodeType::Sequence);
  // Rounded as a plan file writes them: a micrometre and a micro-degree.
  for (const double v : {k.x_mm, k.y_mm, k.z_mm, k.a_deg, k.b_deg, k.c_deg}) {
    node.push_back(format_value(std::round(v * 1e6) / 1e6));
  }
  node.SetStyle(YAML::EmitterStyle::Flow);
  return node;
}

YAML::Node yaml_point(const Eigen::Vector3d& p) {
  YAML::Node node(YAML::NodeType::Sequence);
  for (int i = 0; i < 3; ++i) node.push_back(format_value(p[i]));
  node.SetStyle(YAML::EmitterStyle::Flow);
  return node;
}

void throw_problems(const std::string& what, const std::vector<std::string>& problems) {
  std::string text = what + ": ";
  for (std::size_t i = 0; i < problems.size(); ++i) text += (i > 0 ? "; " : "") + problems[i];
  throw Error(text);
}

std::string markdown_rows(const std::vector<KeyDoc>& rows) {
  const auto cell = [](const std::string& text) {
    std::string out;
    for (const char c : text) out += c == '|' ? std::string("\\|") : std::string(1, c);
    return out;
  };
  std::string out = "| key | default | range | meaning |\n|---|---|---|---|\n";
  for (const KeyDoc& row : rows) {
    out += "| `" + row.key + "` | " + cell(row.fallback) + " | " + cell(row.range) + " | " + cell(row.meaning) + " |\n";
  }
  return out;
}

namespace detail {

MapReader* sub_map(MapReader& top, std::map<std::string, MapReader>& opened, const std::string& path, bool required) {
  if (const auto it = opened.find(path); it != opened.end()) return &it->second;
  const auto dot = path.rfind('.');
  MapReader* parent = &top;
  std::string leaf = path;
  if (dot != std::string::npos) {
    parent = sub_map(top, opened, path.substr(0, dot), required);
    if (parent == nullptr) return nullptr;
    leaf = path.substr(dot + 1);
  }
  if (!required && !parent->has(leaf)) return nullptr;
  return &opened.emplace(path, parent->map(leaf)).first->second;
}

void set_path(YAML::Node& node, std::string_view dotted, const YAML::Node& value) {
  const auto dot = dotted.find('.');
  if (dot == std::string_view::npos) {
    node[std::string(dotted)] = value;
    return;
  }
  const std::string head(dotted.substr(0, dot));
  if (!node[head]) node[head] = YAML::Node(YAML::NodeType::Map);
  YAML::Node child = node[head];
  set_path(child, dotted.substr(dot + 1), value);
}

}  // namespace detail
}  // namespace thermocell::config
