#pragma once

#include <fmt/core.h>
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <functional>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "config/yaml_reader.hpp"
#include "reconstruction/geometry/frames.hpp"

// Key tables: one per configuration struct, each row naming a key, the member it
// fills, its default, its range and its meaning. The loader reads a file
// through its table (read_keys), a struct's check() holds a configuration built in
// code to the same ranges and rules (check_keys), --check-config prints the
// resolved values through it (to_yaml) and config/README.md's key tables are
// rendered from it (markdown_rows); config_test fails when the README and the
// tables disagree.
//
// A row's default is the member's value in a default-constructed struct, so the
// header, the loader and the documentation cannot name different defaults. Rules
// between keys are attached to the row they are reported at (Key::must), and run
// in table order, after that row is read.
namespace thermocell::config {

struct KeyDoc {
  std::string key;
  std::string fallback;  // the default as written in a file, or "required"
  std::string range;
  std::string meaning;
};

enum class Need { Required, Optional };

template <class S>
struct Key {
  // Below the struct's own mapping; a dot opens a sub-mapping ("eki.port").
  std::string key;
  KeyDoc doc;
  bool required = false;
  std::function<void(MapReader& map, std::string_view leaf, S& s)> read;
  std::function<YAML::Node(const S& s)> print;  // empty: --check-config leaves the key out
  // Rows of a nested table, for the documentation, below `prefix`.
  std::function<void(const std::string& prefix, std::vector<KeyDoc>& out)> expand;
  // A problem with the value as read ("" when there is none), reported at this key
  // or at `rule_at` below it.
  std::function<std::string(const S& s)> rule;
  std::string rule_at;
  // The value's own range, checked on a struct that did not come through the
  // reader (check_keys): "" when it is in range. The reader checks the same as it
  // reads, with the file's line. Nested tables check their rows below `at`.
  std::function<void(const S& s, const std::string& at, std::vector<std::string>& problems)> in_range;

  Key must(std::function<std::string(const S& s)> check, std::string at = {}) && {
    rule = std::move(check);
    rule_at = std::move(at);
    return std::move(*this);
  }
};

template <class S>
using KeyTable = std::vector<Key<S>>;

// Values as a file would write them: the shortest text that reads back the same.
inline std::string format_value(double v) {
  return fmt::format("{}", v);
}
inline std::string format_value(int v) {
  return std::to_string(v);
}
inline std::string format_value(bool v) {
  return v ? "true" : "false";
}
inline std::string format_value(const std::string& v) {
  return v;
}
inline std::string format_value(const std::filesystem::path& v) {
  return v.string();
}
std::string format_kuka(const Rigid3d& pose);

YAML::Node yaml_kuka(const Rigid3d& pose);
YAML::Node yaml_point(const Eigen::Vector3d& p);

// The documentation rows of a whole table, nested tables expanded, as Markdown.
template <class S>
std::vector<KeyDoc> documentation(const KeyTable<S>& table, const std::string& prefix = {}) {
  std::vector<KeyDoc> rows;
  for (const Key<S>& k : table) {
    if (k.expand) {
      k.expand(prefix + k.key, rows);
    } else {
      KeyDoc doc = k.doc;
      doc.key = prefix + k.key;
      rows.push_back(std::move(doc));
    }
  }
  return rows;
}
std::string markdown_rows(const std::vector<KeyDoc>& rows);

namespace detail {

// The reader of the sub-mapping `path` ("a" or "a.b") below `top`, opened once;
// nullptr when it is absent and `required` is false.
MapReader* sub_map(MapReader& top, std::map<std::string, MapReader>& opened, const std::string& path, bool required);
void set_path(YAML::Node& node, std::string_view dotted, const YAML::Node& value);

}  // namespace detail

// What is wrong with `s` by its table, one "key: problem" each: every value in its
// range, every rule between keys, nested sections and list elements too. For a
// configuration built in code (tests, tools, the probability-of-detection study),
// which never passes through a reader; the loader runs it too, after reading.
template <class S>
void check_keys(const KeyTable<S>& table, const S& s, const std::string& prefix, std::vector<std::string>& problems) {
  for (const Key<S>& k : table) {
    if (k.in_range) k.in_range(s, prefix + k.key, problems);
    if (k.rule) {
      const std::string problem = k.rule(s);
      if (!problem.empty()) problems.push_back(prefix + k.key + (k.rule_at.empty() ? "" : "." + k.rule_at) + ": " + problem);
    }
  }
}

// Throws Error naming `what` and every problem check_keys finds.
void throw_problems(const std::string& what, const std::vector<std::string>& problems);

template <class S>
void check_config(const KeyTable<S>& table, const S& s, const std::string& what) {
  std::vector<std::string> problems;
  check_keys(table, s, "", problems);
  if (!problems.empty()) throw_problems(what, problems);
}

// Reads every row of `table` from `map` into `s`, then rejects keys no row asked for.
template <class S>
void read_keys(MapReader& map, const KeyTable<S>& table, S& s) {
  std::map<std::string, MapReader> opened;
  for (const Key<S>& k : table) {
    const auto dot = k.key.rfind('.');
    MapReader* at = &map;
    std::string leaf = k.key;
    if (dot != std::string::npos) {
      if (MapReader* sub = detail::sub_map(map, opened, k.key.substr(0, dot), k.required)) {
        at = sub;
        leaf = k.key.substr(dot + 1);
        k.read(*at, leaf, s);
      }
    } else {
      k.read(*at, leaf, s);
    }
    if (k.rule) {
      const std::string problem = k.rule(s);
      if (!problem.empty()) at->fail(k.rule_at.empty() ? leaf : leaf + "." + k.rule_at, problem);
    }
  }
  for (auto& [path, sub] : opened) sub.done();
  map.done();
}

// A whole file read through its table into `s` (what the loader set before, such
// as the file's own path, is kept).
template <class S>
S read_file(const std::filesystem::path& file, const KeyTable<S>& table, S s = S{},
            const std::filesystem::path& relative_to = {}) {
  const auto source = load_yaml(file, relative_to);
  MapReader top(source, source->root, "");
  read_keys(top, table, s);
  return s;
}

// The resolved values of `s` as a YAML mapping, in table order.
template <class S>
YAML::Node to_yaml(const KeyTable<S>& table, const S& s) {
  YAML::Node node(YAML::NodeType::Map);
  for (const Key<S>& k : table) {
    if (!k.print) continue;
    const YAML::Node value = k.print(s);
    if (!value.IsNull()) detail::set_path(node, k.key, value);  // null: the key does not apply
  }
  return node;
}

// ---- Row factories -------------------------------------------------------------

template <class S, class M>
KeyDoc leaf_doc(M S::*member, Need need, std::string range, std::string meaning) {
  return {{}, need == Need::Required ? "required" : format_value(S{}.*member), std::move(range), std::move(meaning)};
}

// A row that fills `member` with what `value` reads at its key: always when the
// key is required, else only when the file has it.
template <class S, class M, class Read>
Key<S> member_key(std::string key, M S::*member, Need need, KeyDoc doc, Read value) {
  Key<S> k;
  k.key = std::move(key);
  k.required = need == Need::Required;
  k.doc = std::move(doc);
  if (need == Need::Optional && k.doc.fallback.empty()) k.doc.fallback = "none";
  k.read = [member, need, value](MapReader& map, std::string_view leaf, S& s) {
    if (need == Need::Required || map.has(leaf)) s.*member = value(map, leaf);
  };
  return k;
}

template <class S>
Key<S> integer(std::string key, int S::*member, std::int64_t lo, std::int64_t hi, std::string meaning,
               Need need = Need::Optional) {
  Key<S> k = member_key<S>(
      std::move(key), member, need, leaf_doc(member, need, fmt::format("[{}, {}]", lo, hi), std::move(meaning)),
      [lo, hi](MapReader& map, std::string_view leaf) { return static_cast<int>(map.integer(leaf, lo, hi)); });
  k.print = [member](const S& s) { return YAML::Node(s.*member); };
  k.in_range = [member, lo, hi](const S& s, const std::string& at, std::vector<std::string>& problems) {
    if (s.*member < lo || s.*member > hi) problems.push_back(fmt::format("{}: {} is outside [{}, {}]", at, s.*member, lo, hi));
  };
  return k;
}

template <class S>
Key<S> real(std::string key, double S::*member, double lo, double hi, std::string meaning, Need need = Need::Optional) {
  Key<S> k = member_key<S>(std::move(key), member, need,
                           leaf_doc(member, need, fmt::format("[{}, {}]", lo, hi), std::move(meaning)),
                           [lo, hi](MapReader& map, std::string_view leaf) { return map.real(leaf, lo, hi); });
  k.print = [member](const S& s) { return YAML::Node(format_value(s.*member)); };
  k.in_range = [member, lo, hi](const S& s, const std::string& at, std::vector<std::string>& problems) {
    const double v = s.*member;
    if (!(v >= lo && v <= hi)) problems.push_back(fmt::format("{}: {} is outside [{}, {}]", at, v, lo, hi));  // NaN too
  };
  return k;
}

template <class S>
Key<S> boolean(std::string key, bool S::*member, std::string meaning) {
  Key<S> k = member_key<S>(std::move(key), member, Need::Optional,
                           leaf_doc(member, Need::Optional, "true, false", std::move(meaning)),
                           [](MapReader& map, std::string_view leaf) { return map.boolean(leaf); });
  k.print = [member](const S& s) { return YAML::Node(s.*member); };
  return k;
}

template <class S>
Key<S> text(std::string key, std::string S::*member, std::string meaning, Need need = Need::Required) {
  Key<S> k = member_key<S>(std::move(key), member, need, leaf_doc(member, need, "", std::move(meaning)),
                           [](MapReader& map, std::string_view leaf) { return map.text(leaf); });
  k.print = [member](const S& s) { return YAML::Node(s.*member); };
  if (need == Need::Required) {
    k.in_range = [member](const S& s, const std::string& at, std::vector<std::string>& problems) {
      if ((s.*member).empty()) problems.push_back(at + ": required, and empty");
    };
  }
  return k;
}

// A relative path resolves against the folder of the file that names it.
template <class S>
Key<S> path(std::string key, std::filesystem::path S::*member, PathKind kind, std::string meaning,
            Need need = Need::Required) {
  const char* range = kind == PathKind::File ? "a file" : kind == PathKind::Directory ? "a folder" : "a path";
  Key<S> k = member_key<S>(std::move(key), member, need, leaf_doc(member, need, range, std::move(meaning)),
                           [kind](MapReader& map, std::string_view leaf) { return map.path(leaf, kind); });
  k.print = [member](const S& s) { return YAML::Node((s.*member).string()); };
  return k;
}

template <class S, class E>
Key<S> choice(std::string key, E S::*member, std::vector<std::pair<std::string_view, E>> options, std::string meaning,
              Need need = Need::Optional) {
  const auto name_of = [options](E e) {
    for (const auto& [name, value] : options) {
      if (value == e) return std::string(name);
    }
    return std::string("?");
  };
  std::string range;
  for (const auto& [name, value] : options) range += (range.empty() ? "`" : ", `") + std::string(name) + "`";
  Key<S> k = member_key<S>(
      std::move(key), member, need,
      {{}, need == Need::Required ? "required" : "`" + name_of(S{}.*member) + "`", range, std::move(meaning)},
      [options](MapReader& map, std::string_view leaf) { return map.choice<E>(leaf, std::span(options)); });
  k.print = [member, name_of](const S& s) { return YAML::Node(name_of(s.*member)); };
  return k;
}

// A choice among the values of an enum that run 0 ... last, each by the name its
// to_string gives: a file, --check-config and a log spell a value alike.
template <class S, class E>
Key<S> choice(std::string key, E S::*member, E last, std::string meaning, Need need = Need::Optional) {
  std::vector<std::pair<std::string_view, E>> options;
  for (int i = 0; i <= static_cast<int>(last); ++i)
    options.emplace_back(to_string(static_cast<E>(i)), static_cast<E>(i));
  return choice<S, E>(std::move(key), member, std::move(options), std::move(meaning), need);
}

// A KUKA frame [X, Y, Z, A, B, C].
template <class S>
Key<S> kuka_frame(std::string key, Rigid3d S::*member, std::string meaning, Need need = Need::Required) {
  Key<S> k = member_key<S>(
      std::move(key), member, need,
      {{}, need == Need::Required ? "required" : format_kuka(S{}.*member), "KUKA frame", std::move(meaning)},
      [](MapReader& map, std::string_view leaf) { return map.kuka_pose(leaf); });
  k.print = [member](const S& s) { return yaml_kuka(s.*member); };
  return k;
}

// A point [x, y, z] in part coordinates (mm).
template <class S>
Key<S> point_key(std::string key, Eigen::Vector3d S::*member, std::string meaning, Need need = Need::Required) {
  const Eigen::Vector3d d = S{}.*member;
  Key<S> k = member_key<S>(std::move(key), member, need,
                           {{},
                            need == Need::Required ? "required" : fmt::format("[{}, {}, {}]", d.x(), d.y(), d.z()),
                            "a point",
                            std::move(meaning)},
                           [](MapReader& map, std::string_view leaf) { return map.point3(leaf); });
  k.print = [member](const S& s) { return yaml_point(s.*member); };
  return k;
}

// A key read and printed by hand, for values with rules of their own.
template <class S>
Key<S> custom(std::string key, KeyDoc doc, std::function<void(MapReader&, std::string_view, S&)> read,
              std::function<YAML::Node(const S&)> print = {}, Need need = Need::Optional) {
  Key<S> k;
  k.key = std::move(key);
  k.required = need == Need::Required;
  k.doc = std::move(doc);
  k.read = std::move(read);
  k.print = std::move(print);
  return k;
}

// `comment`: free text allowed at the top of every file, kept nowhere.
template <class S>
Key<S> comment() {
  return custom<S>("comment", {{}, "none", "", "free text"},
                   [](MapReader& map, std::string_view leaf, S&) { map.text_or(leaf, ""); });
}

// A sub-mapping read with the table of its own struct.
template <class S, class T>
Key<S> section(std::string key, T S::*member, const KeyTable<T>& (*table)(), Need need = Need::Required) {
  Key<S> k;
  k.key = std::move(key);
  k.required = need == Need::Required;
  k.read = [member, table, need](MapReader& map, std::string_view leaf, S& s) {
    if (need == Need::Optional && !map.has(leaf)) return;
    MapReader sub = map.map(leaf);
    read_keys(sub, table(), s.*member);
  };
  k.print = [member, table](const S& s) { return to_yaml(table(), s.*member); };
  k.expand = [table](const std::string& prefix, std::vector<KeyDoc>& out) {
    for (KeyDoc& doc : documentation(table(), prefix + ".")) out.push_back(std::move(doc));
  };
  k.in_range = [member, table](const S& s, const std::string& at, std::vector<std::string>& problems) {
    check_keys(table(), s.*member, at + ".", problems);
  };
  return k;
}

// What a list checks of each element against the elements before it and the parent.
template <class S, class T>
struct ElementRule {
  std::string at;  // the element's key the problem is reported at
  std::function<std::string(const S& parent, std::span<const T> before, const T& element)> check;
};

enum class ListPrint { Elements, Count };

// A list of mappings, each read with the table of its struct.
template <class S, class T>
Key<S> list(std::string key, std::vector<T> S::*member, const KeyTable<T>& (*table)(), std::size_t min_size,
            std::string meaning, std::vector<ElementRule<S, T>> rules = {}, ListPrint print = ListPrint::Elements) {
  Key<S> k;
  k.key = std::move(key);
  k.required = min_size > 0;
  k.doc = {{},
           min_size > 0 ? "required" : "none",
           min_size > 0 ? fmt::format("at least {}", min_size) : "",
           std::move(meaning)};
  k.read = [member, table, min_size, rules](MapReader& map, std::string_view leaf, S& s) {
    if (min_size == 0 && !map.has(leaf)) return;
    SequenceReader elements = map.sequence(leaf);
    if (elements.size() < min_size) {
      elements.fail_here(fmt::format("expected at least {} element{}", min_size, min_size == 1 ? "" : "s"));
    }
    std::vector<T>& out = s.*member;
    out.clear();
    for (std::size_t i = 0; i < elements.size(); ++i) {
      MapReader element = elements.map(i);
      T value{};
      read_keys(element, table(), value);
      for (const auto& rule : rules) {
        const std::string problem = rule.check(s, std::span<const T>(out), value);
        if (!problem.empty()) element.fail(rule.at, problem);
      }
      out.push_back(std::move(value));
    }
  };
  k.print = [member, table, print](const S& s) {
    if (print == ListPrint::Count) return YAML::Node((s.*member).size());
    YAML::Node node(YAML::NodeType::Sequence);
    for (const T& value : s.*member) node.push_back(to_yaml(table(), value));
    return node;
  };
  k.in_range = [member, table, min_size, rules](const S& s, const std::string& at, std::vector<std::string>& problems) {
    const std::vector<T>& elements = s.*member;
    if (elements.size() < min_size) problems.push_back(fmt::format("{}: {} element(s), at least {} needed", at, elements.size(), min_size));
    for (std::size_t i = 0; i < elements.size(); ++i) {
      const std::string element_at = fmt::format("{}[{}]", at, i);
      check_keys(table(), elements[i], element_at + ".", problems);
      for (const auto& rule : rules) {
        const std::string problem = rule.check(s, std::span<const T>(elements.data(), i), elements[i]);
        if (!problem.empty()) problems.push_back(element_at + "." + rule.at + ": " + problem);
      }
    }
  };
  k.expand = [table, doc = k.doc](const std::string& prefix, std::vector<KeyDoc>& out) {
    KeyDoc head_doc = doc;
    head_doc.key = prefix;
    out.push_back(std::move(head_doc));
    for (KeyDoc& row : documentation(table(), prefix + "[].")) out.push_back(std::move(row));
  };
  return k;
}

}  // namespace thermocell::config
