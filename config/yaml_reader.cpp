#include "config/yaml_reader.hpp"

#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include "reconstruction/geometry/frames.hpp"

namespace thermocell::config {
namespace fs = std::filesystem;

namespace {

// yaml-cpp marks are 0-based; editors count from 1.
int line_of(const YAML::Node& node) { return node.Mark().line + 1; }
int column_of(const YAML::Node& node) { return node.Mark().column + 1; }

std::string format_number(double v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

}  // namespace

std::string describe_value(const YAML::Node& node) {
  switch (node.Type()) {
    case YAML::NodeType::Null:
      return "nothing";
    case YAML::NodeType::Scalar:
      return "'" + node.Scalar() + "'";
    case YAML::NodeType::Sequence:
      return "a list of " + std::to_string(node.size());
    case YAML::NodeType::Map:
      return "a mapping";
    case YAML::NodeType::Undefined:
      break;
  }
  return "nothing";
}

void fail_at_node(const YamlSource& source, const YAML::Node& node, const std::string& path,
                  const std::string& problem) {
  throw ConfigError(source.file, line_of(node), column_of(node), path, problem);
}

double read_real(const YamlSource& source, const YAML::Node& node, const std::string& path, double lo,
                 double hi) {
  const std::string expected =
      "expected a number in [" + format_number(lo) + ", " + format_number(hi) + "]";
  double value = 0;
  if (!node.IsScalar() || !YAML::convert<double>::decode(node, value) || !std::isfinite(value)) {
    fail_at_node(source, node, path, expected + ", got " + describe_value(node));
  }
  if (value < lo || value > hi) fail_at_node(source, node, path, expected + ", got " + node.Scalar());
  return value;
}

std::shared_ptr<const YamlSource> load_yaml(const fs::path& file, const fs::path& relative_to) {
  std::ifstream in(file);
  if (!in) throw ConfigError(file, 0, 0, "", "cannot open the file");
  auto source = std::make_shared<YamlSource>();
  source->file = file;
  source->dir = relative_to.empty() ? fs::absolute(file).parent_path() : fs::absolute(relative_to);
  try {
    source->root = YAML::Load(in);
  } catch (const YAML::Exception& e) {
    throw ConfigError(file, e.mark.line + 1, e.mark.column + 1, "", "YAML syntax error: " + e.msg);
  }
  return source;
}

MapReader::MapReader(std::shared_ptr<const YamlSource> source, YAML::Node node, std::string key_path)
    : source_(std::move(source)), node_(std::move(node)), key_path_(std::move(key_path)) {
  if (!node_.IsMap()) {
    fail_at_node(*source_, node_, key_path_.empty() ? "(top level)" : key_path_,
                 "expected a mapping of keys, got " + describe_value(node_));
  }
  // yaml-cpp keeps the last of two equal keys silently; a duplicated key in a
  // hand-edited file is almost always a mistake, so name it.
  std::set<std::string> seen;
  for (const auto& entry : node_) {
    // `? [a, b] : 1` is YAML, but no key of ours is a list or a mapping.
    if (!entry.first.IsScalar()) {
      fail_at_node(*source_, entry.first, key_path_.empty() ? "(top level)" : key_path_,
                   "a key must be plain text, got " + describe_value(entry.first));
    }
    const std::string key = entry.first.as<std::string>();
    if (!seen.insert(key).second) fail_at_node(*source_, entry.first, child_path(key), "duplicate key");
  }
}

std::string MapReader::child_path(std::string_view key) const {
  return key_path_.empty() ? std::string(key) : key_path_ + "." + std::string(key);
}

void MapReader::fail(std::string_view key, const std::string& problem) const {
  const YAML::Node child = node_[std::string(key)];
  if (child.IsDefined()) fail_at_node(*source_, child, child_path(key), problem);
  fail_at_node(*source_, node_, child_path(key), problem);
}

void MapReader::fail_here(const std::string& problem) const {
  fail_at_node(*source_, node_, key_path_.empty() ? "(top level)" : key_path_, problem);
}

bool MapReader::has(std::string_view key) {
  asked_.emplace(key);
  const YAML::Node child = node_[std::string(key)];
  return child.IsDefined() && !child.IsNull();
}

YAML::Node MapReader::required_node(std::string_view key) {
  if (!has(key)) fail_at_node(*source_, node_, child_path(key), "missing (required key)");
  return node_[std::string(key)];
}

double MapReader::real(std::string_view key, double lo, double hi) {
  return read_real(*source_, required_node(key), child_path(key), lo, hi);
}

double MapReader::real_or(std::string_view key, double fallback, double lo, double hi) {
  return has(key) ? real(key, lo, hi) : fallback;
}

std::int64_t MapReader::integer(std::string_view key, std::int64_t lo, std::int64_t hi) {
  const YAML::Node node = required_node(key);
  const std::string expected =
      "expected a whole number in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  std::int64_t value = 0;
  if (!node.IsScalar() || !YAML::convert<std::int64_t>::decode(node, value)) {
    fail_at_node(*source_, node, child_path(key), expected + ", got " + describe_value(node));
  }
  if (value < lo || value > hi) fail_at_node(*source_, node, child_path(key), expected + ", got " + node.Scalar());
  return value;
}

std::int64_t MapReader::integer_or(std::string_view key, std::int64_t fallback, std::int64_t lo, std::int64_t hi) {
  return has(key) ? integer(key, lo, hi) : fallback;
}

bool MapReader::boolean(std::string_view key) {
  const YAML::Node node = required_node(key);
  bool value = false;
  if (!node.IsScalar() || !YAML::convert<bool>::decode(node, value)) {
    fail_at_node(*source_, node, child_path(key), "expected true or false, got " + describe_value(node));
  }
  return value;
}

std::string MapReader::text(std::string_view key) {
  const YAML::Node node = required_node(key);
  if (!node.IsScalar() || node.Scalar().empty()) {
    fail_at_node(*source_, node, child_path(key), "expected a text value, got " + describe_value(node));
  }
  return node.Scalar();
}

std::string MapReader::text_or(std::string_view key, std::string fallback) {
  return has(key) ? text(key) : std::move(fallback);
}

namespace {

// `given` against the folder of the file it is written in; the problem when it is
// not what `must_exist` asks for.
std::pair<fs::path, std::string> resolve_path(const YamlSource& source, const fs::path& given, PathKind must_exist) {
  const fs::path resolved = (given.is_absolute() ? given : source.dir / given).lexically_normal();
  std::error_code ec;
  const auto status = fs::status(resolved, ec);
  if (must_exist == PathKind::File && !fs::is_regular_file(status)) {
    return {resolved, "expected an existing file, but '" + resolved.string() + "' is not one"};
  }
  if (must_exist == PathKind::Directory && !fs::is_directory(status)) {
    return {resolved, "expected an existing folder, but '" + resolved.string() + "' is not one"};
  }
  return {resolved, ""};
}

}  // namespace

fs::path MapReader::path(std::string_view key, PathKind must_exist) {
  const auto [resolved, problem] = resolve_path(*source_, text(key), must_exist);
  if (!problem.empty()) fail(key, problem);
  return resolved;
}

std::string MapReader::choice_failure(std::string_view key, const std::vector<std::string_view>& names) const {
  std::string problem = "expected one of ";
  for (std::size_t i = 0; i < names.size(); ++i) problem += (i ? ", " : "") + std::string(names[i]);
  return problem + ", got '" + node_[std::string(key)].Scalar() + "'";
}

Rigid3d MapReader::kuka_pose(std::string_view key) {
  const YAML::Node node = required_node(key);
  const std::string path = child_path(key);
  if (!node.IsSequence() || node.size() != 6) {
    fail_at_node(*source_, node, path,
                 "expected a KUKA frame [X, Y, Z, A, B, C] in mm and degrees, got " + describe_value(node));
  }
  constexpr double kMaxReach = 1e5;  // mm; no cell is 100 m across
  KukaPose pose;
  pose.x_mm = read_real(*source_, node[0], path + "[0]", -kMaxReach, kMaxReach);
  pose.y_mm = read_real(*source_, node[1], path + "[1]", -kMaxReach, kMaxReach);
  pose.z_mm = read_real(*source_, node[2], path + "[2]", -kMaxReach, kMaxReach);
  pose.a_deg = read_real(*source_, node[3], path + "[3]", -360, 360);
  pose.b_deg = read_real(*source_, node[4], path + "[4]", -360, 360);
  pose.c_deg = read_real(*source_, node[5], path + "[5]", -360, 360);
  return from_kuka(pose);
}

namespace {

Eigen::Vector3d read_point3(const YamlSource& source, const YAML::Node& node, const std::string& path) {
  if (!node.IsSequence() || node.size() != 3) {
    fail_at_node(source, node, path, "expected a point [x, y, z] in mm, got " + describe_value(node));
  }
  constexpr double kMax = 1e5;
  return {read_real(source, node[0], path + "[0]", -kMax, kMax),
          read_real(source, node[1], path + "[1]", -kMax, kMax),
          read_real(source, node[2], path + "[2]", -kMax, kMax)};
}

}  // namespace

Eigen::Vector3d MapReader::point3(std::string_view key) {
  return read_point3(*source_, required_node(key), child_path(key));
}

MapReader MapReader::map(std::string_view key) { return MapReader(source_, required_node(key), child_path(key)); }

SequenceReader MapReader::sequence(std::string_view key) {
  return SequenceReader(source_, required_node(key), child_path(key));
}

void MapReader::done() {
  for (const auto& entry : node_) {
    const std::string key = entry.first.as<std::string>();
    if (asked_.count(key) != 0) continue;
    std::string known;
    for (const auto& k : asked_) known += (known.empty() ? "" : ", ") + k;
    fail_at_node(*source_, entry.first, child_path(key), "unknown key (known here: " + known + ")");
  }
}

SequenceReader::SequenceReader(std::shared_ptr<const YamlSource> source, YAML::Node node, std::string key_path)
    : source_(std::move(source)), node_(std::move(node)), key_path_(std::move(key_path)) {
  if (!node_.IsSequence()) fail_here("expected a list, got " + describe_value(node_));
}

std::string SequenceReader::element_path(std::size_t i) const {
  return key_path_ + "[" + std::to_string(i) + "]";
}

MapReader SequenceReader::map(std::size_t i) const { return MapReader(source_, node_[i], element_path(i)); }

double SequenceReader::real(std::size_t i, double lo, double hi) const {
  return read_real(*source_, node_[i], element_path(i), lo, hi);
}

std::string SequenceReader::text(std::size_t i) const {
  const YAML::Node node = node_[i];
  if (!node.IsScalar() || node.Scalar().empty()) fail_at(i, "expected a text value, got " + describe_value(node));
  return node.Scalar();
}

Eigen::Vector3d SequenceReader::point3(std::size_t i) const {
  return read_point3(*source_, node_[i], element_path(i));
}

fs::path SequenceReader::path(std::size_t i, PathKind must_exist) const {
  const auto [resolved, problem] = resolve_path(*source_, text(i), must_exist);
  if (!problem.empty()) fail_at(i, problem);
  return resolved;
}

void SequenceReader::fail_here(const std::string& problem) const {
  fail_at_node(*source_, node_, key_path_, problem);
}

void SequenceReader::fail_at(std::size_t i, const std::string& problem) const {
  fail_at_node(*source_, node_[i], element_path(i), problem);
}

}  // namespace thermocell::config
