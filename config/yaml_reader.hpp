#pragma once

#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <initializer_list>
#include <memory>
#include <optional>
#include <set>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "core/error.hpp"
#include "reconstruction/geometry/rigid.hpp"

namespace thermocell::config {

// One loaded YAML file. Readers keep a reference to it so that every error can
// name the file, and relative paths resolve against the file's folder.
struct YamlSource {
  std::filesystem::path file;  // as given, for messages
  std::filesystem::path dir;   // absolute folder of the file
  YAML::Node root;
};

// Loads and parses a file; a missing file or a YAML syntax error is a ConfigError.
// Its relative paths are named from its own folder, or from `relative_to`.
std::shared_ptr<const YamlSource> load_yaml(const std::filesystem::path& file, const std::filesystem::path& relative_to = {});

enum class PathKind { File, Directory, Any };

class SequenceReader;

// Reads one YAML mapping. Every lookup records its key, so done() can reject keys
// that nothing asked for: a typo in a configuration is an error, not a default.
// Every problem throws ConfigError naming file, line, column and the dotted key.
class MapReader {
 public:
  MapReader(std::shared_ptr<const YamlSource> source, YAML::Node node, std::string key_path);

  bool has(std::string_view key);

  double real(std::string_view key, double lo, double hi);
  double real_or(std::string_view key, double fallback, double lo, double hi);
  std::int64_t integer(std::string_view key, std::int64_t lo, std::int64_t hi);
  std::int64_t integer_or(std::string_view key, std::int64_t fallback, std::int64_t lo, std::int64_t hi);
  bool boolean(std::string_view key);
  std::string text(std::string_view key);
  std::string text_or(std::string_view key, std::string fallback);

  // A relative path resolves against the folder of this file; the result is absolute.
  std::filesystem::path path(std::string_view key, PathKind must_exist);

  template <class E>
  E choice(std::string_view key, std::span<const std::pair<std::string_view, E>> options);
  template <class E>
  E choice(std::string_view key, std::initializer_list<std::pair<std::string_view, E>> options);
  template <class E>
  E choice_or(std::string_view key, E fallback, std::initializer_list<std::pair<std::string_view, E>> options);

  // A KUKA frame [X, Y, Z, A, B, C] in millimetres and degrees.
  Rigid3d kuka_pose(std::string_view key);
  Eigen::Vector3d point3(std::string_view key);

  MapReader map(std::string_view key);
  SequenceReader sequence(std::string_view key);

  // Throws for the first key that no lookup asked for, listing the known ones.
  void done();

  [[noreturn]] void fail(std::string_view key, const std::string& problem) const;
  [[noreturn]] void fail_here(const std::string& problem) const;
  const std::string& key_path() const { return key_path_; }
  const YamlSource& source() const { return *source_; }

 private:
  YAML::Node required_node(std::string_view key);
  std::string child_path(std::string_view key) const;
  std::string choice_failure(std::string_view key,
                             const std::vector<std::string_view>& names) const;

  std::shared_ptr<const YamlSource> source_;
  YAML::Node node_;
  std::string key_path_;
  std::set<std::string, std::less<>> asked_;
};

// Reads one YAML sequence; elements are addressed as key[i] in messages.
class SequenceReader {
 public:
  SequenceReader(std::shared_ptr<const YamlSource> source, YAML::Node node, std::string key_path);

  std::size_t size() const { return node_.size(); }
  MapReader map(std::size_t i) const;
  double real(std::size_t i, double lo, double hi) const;
  std::string text(std::size_t i) const;
  Eigen::Vector3d point3(std::size_t i) const;
  // As MapReader::path: relative to this file's folder, absolute.
  std::filesystem::path path(std::size_t i, PathKind must_exist) const;
  [[noreturn]] void fail_here(const std::string& problem) const;
  [[noreturn]] void fail_at(std::size_t i, const std::string& problem) const;
  const std::string& key_path() const { return key_path_; }

 private:
  std::string element_path(std::size_t i) const;

  std::shared_ptr<const YamlSource> source_;
  YAML::Node node_;
  std::string key_path_;
};

// Scalar helpers shared by both readers; `path` is the dotted key for messages.
[[noreturn]] void fail_at_node(const YamlSource& source, const YAML::Node& node, const std::string& path,
                               const std::string& problem);
double read_real(const YamlSource& source, const YAML::Node& node, const std::string& path, double lo, double hi);
std::string describe_value(const YAML::Node& node);

template <class E>
E MapReader::choice(std::string_view key, std::initializer_list<std::pair<std::string_view, E>> options) {
  return choice<E>(key, std::span<const std::pair<std::string_view, E>>(options.begin(), options.size()));
}

template <class E>
E MapReader::choice(std::string_view key, std::span<const std::pair<std::string_view, E>> options) {
  const std::string value = text(key);
  std::vector<std::string_view> names;
  for (const auto& [name, e] : options) {
    if (value == name) return e;
    names.push_back(name);
  }
  fail(key, choice_failure(key, names));
}

template <class E>
E MapReader::choice_or(std::string_view key, E fallback,
                       std::initializer_list<std::pair<std::string_view, E>> options) {
  if (!has(key)) return fallback;
  return choice(key, options);
}

}  // namespace thermocell::config
