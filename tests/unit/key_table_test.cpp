#include <catch2/catch.hpp>

#include <fstream>
#include <set>
#include <sstream>

#include "config/keys.hpp"
#include "config/load.hpp"
#include "core/error.hpp"
#include "tests/support/temp_dir.hpp"

namespace fs = std::filesystem;
using thermocell::ConfigError;
using namespace thermocell::config;

namespace {

struct Item {
  std::string name;
  int count = 0;
};

struct Toy {
  enum class Colour { Red, Blue };
  int port = 7;
  double gain = 1.5;
  bool fast = true;
  Colour colour = Colour::Blue;
  double limit = 0;
  std::vector<Item> items;
};

const KeyTable<Item>& item_keys() {
  static const KeyTable<Item> table{text("name", &Item::name, "its name"),
                                    integer("count", &Item::count, 0, 9, "how many", Need::Required)};
  return table;
}

const KeyTable<Toy>& toy_keys() {
  static const KeyTable<Toy> table{
      integer("port", &Toy::port, 1, 100, "a port"),
      real("link.gain", &Toy::gain, 0, 10, "in a sub-mapping"),
      boolean("link.fast", &Toy::fast, "a switch"),
      choice<Toy, Toy::Colour>("colour", &Toy::colour, {{"red", Toy::Colour::Red}, {"blue", Toy::Colour::Blue}},
                               "a | pipe"),
      real("limit", &Toy::limit, 0, 100, "must exceed the gain", Need::Required).must([](const Toy& t) {
        return t.limit > t.gain ? std::string() : std::string("must exceed link.gain");
      }),
      list<Toy, Item>("items", &Toy::items, &item_keys, 0, "things",
                      {{"name", [](const Toy&, std::span<const Item> before, const Item& item) {
                          for (const Item& b : before) {
                            if (b.name == item.name) return std::string("appears twice");
                          }
                          return std::string();
                        }}})};
  return table;
}

Toy read_toy(const std::string& yaml) {
  thermocell::test::TempDir dir;
  return read_file(dir.write("toy.yaml", yaml), toy_keys());
}

ConfigError toy_error(const std::string& yaml) {
  try {
    read_toy(yaml);
  } catch (const ConfigError& e) {
    return e;
  }
  FAIL("expected a ConfigError for: " << yaml);
  throw;
}

std::string read_text(const fs::path& file) {
  std::ifstream in(file);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The key paths of a printed configuration (list elements as key[].x), and of
// those the ones that hold a value rather than a mapping.
void map_paths(const YAML::Node& node, const std::string& prefix, std::set<std::string>& all,
               std::set<std::string>& values) {
  for (const auto& entry : node) {
    const std::string key = prefix + entry.first.as<std::string>();
    all.insert(key);
    if (entry.second.IsMap()) {
      map_paths(entry.second, key + ".", all, values);
    } else {
      values.insert(key);
    }
    if (entry.second.IsSequence() && entry.second.size() > 0 && entry.second[0].IsMap()) {
      for (const auto& element : entry.second) map_paths(element, key + "[].", all, values);
    }
  }
}

}  // namespace

TEST_CASE("A key table reads defaults from the struct and values from the file", "[config][keys]") {
  const Toy toy = read_toy("limit: 5\nlink: {fast: false}\nitems: [{name: a, count: 2}, {count: 3, name: b}]\n");
  CHECK(toy.port == 7);
  CHECK(toy.gain == 1.5);
  CHECK_FALSE(toy.fast);
  CHECK(toy.colour == Toy::Colour::Blue);
  CHECK(toy.limit == 5);
  REQUIRE(toy.items.size() == 2);
  CHECK(toy.items[1].name == "b");
  CHECK(toy.items[1].count == 3);

  const Toy red = read_toy("port: 9\ncolour: red\nlimit: 2\n");
  CHECK(red.port == 9);
  CHECK(red.colour == Toy::Colour::Red);
  CHECK(red.items.empty());
}

TEST_CASE("A key table names the key of every problem, in sub-mappings and list elements too", "[config][keys]") {
  SECTION("a required key is missing") {
    const ConfigError e = toy_error("port: 9\n");
    CHECK(e.key() == "limit");
    CHECK(e.problem() == "missing (required key)");
  }
  SECTION("a value in a sub-mapping is out of range") {
    const ConfigError e = toy_error("limit: 50\nlink: {gain: 11}\n");
    CHECK(e.key() == "link.gain");
    CHECK(e.problem() == "expected a number in [0, 10], got 11");
  }
  SECTION("a rule between keys is reported at its row") {
    const ConfigError e = toy_error("limit: 1\n");
    CHECK(e.key() == "limit");
    CHECK(e.line() == 1);
    CHECK(e.problem() == "must exceed link.gain");
  }
  SECTION("an unknown key in a sub-mapping") {
    const ConfigError e = toy_error("limit: 5\nlink: {gian: 2}\n");
    CHECK(e.key() == "link.gian");
    CHECK_THAT(e.problem(), Catch::StartsWith("unknown key (known here: "));
  }
  SECTION("a rule across list elements") {
    const ConfigError e = toy_error("limit: 5\nitems:\n  - {name: a, count: 1}\n  - {name: a, count: 2}\n");
    CHECK(e.key() == "items[1].name");
    CHECK(e.line() == 4);
    CHECK(e.problem() == "appears twice");
  }
  SECTION("a required key of a list element") {
    const ConfigError e = toy_error("limit: 5\nitems: [{name: a}]\n");
    CHECK(e.key() == "items[0].count");
  }
  SECTION("a choice that is not one") {
    const ConfigError e = toy_error("limit: 5\ncolour: green\n");
    CHECK(e.problem() == "expected one of red, blue, got 'green'");
  }
}

TEST_CASE("A key table documents its rows, nested rows expanded, defaults from the struct", "[config][keys]") {
  const std::string table = markdown_rows(documentation(toy_keys()));
  CHECK_THAT(table, Catch::StartsWith("| key | default | range | meaning |\n|---|---|---|---|\n"));
  CHECK_THAT(table, Catch::Contains("| `port` | 7 | [1, 100] | a port |\n"));
  CHECK_THAT(table, Catch::Contains("| `link.gain` | 1.5 | [0, 10] | in a sub-mapping |\n"));
  CHECK_THAT(table, Catch::Contains("| `colour` | `blue` | `red`, `blue` | a \\| pipe |\n"));
  CHECK_THAT(table, Catch::Contains("| `limit` | required | [0, 100] | must exceed the gain |\n"));
  CHECK_THAT(table, Catch::Contains("| `items[].count` | required | [0, 9] | how many |\n"));
  const YAML::Node printed = to_yaml(toy_keys(), read_toy("limit: 5\n"));
  CHECK(printed["link"]["gain"].as<double>() == 1.5);
  CHECK(printed["colour"].as<std::string>() == "blue");
}

TEST_CASE("config/README.md shows the key tables the loader reads", "[config][keys]") {
  const fs::path readme = thermocell::test::source_dir() / "config/README.md";
  const std::string text = read_text(readme);
  std::string expected = text;
  for (const std::string_view format : kKeyTableFormats) {
    const std::string begin = "<!-- keys " + std::string(format) + " -->\n";
    const std::string end = "<!-- end keys -->";
    const auto from = expected.find(begin);
    INFO("config/README.md lacks the marker " << begin);
    REQUIRE(from != std::string::npos);
    const auto to = expected.find(end, from);
    REQUIRE(to != std::string::npos);
    expected.replace(from + begin.size(), to - from - begin.size(), readme_key_table(format));
  }
  if (expected != text) {
    const fs::path written = fs::absolute("config-README.md");
    std::ofstream(written) << expected;
    FAIL("config/README.md disagrees with the key tables in config/keys.cpp; the README they give is "
         << written.string() << " (copy it over config/README.md)");
  }
}

TEST_CASE("The resolved print of check-config holds every key of the cell tables", "[config][keys]") {
  for (const char* file : {"config/cells/demo.yaml", "config/cells/kuka-cell.example.yaml"}) {
    const CellConfig cell = load_cell(thermocell::test::source_dir() / file);
    std::set<std::string> printed;
    std::set<std::string> values;
    map_paths(YAML::Load(describe(cell)), "", printed, values);
    std::set<std::string> documented;
    for (const KeyDoc& row : documentation(cell_keys())) documented.insert(row.key);
    // Keys that are read but not printed: the file kind, free text, and what a
    // shipped cell does not use (no mesh part, no log file, no camera features).
    const std::set<std::string> unprinted{"format",
                                          "comment",
                                          "logging.file",
                                          "devices.camera.features",
                                          "devices.camera.features[].name",
                                          "devices.camera.features[].value"};
    for (const std::string& key : documented) {
      if (unprinted.count(key) != 0) continue;
      if (key == "simulation.scene" && !cell.scene) continue;
      if (key.rfind("plant.mqtt", 0) == 0 && !cell.plant.mqtt) continue;  // the demo cell publishes nothing
      if (key.rfind("web.", 0) == 0 && !cell.web) continue;               // the hardware example serves no page
      INFO(file << ": documented key " << key);
      CHECK(printed.count(key) == 1);
    }
    const std::set<std::string> derived{"file"};
    for (const std::string& key : values) {
      if (key.rfind("plans[].file.", 0) == 0 || key.rfind("simulation.scene.", 0) == 0) continue;
      if (derived.count(key) != 0) continue;
      INFO(file << ": printed key " << key);
      CHECK(documented.count(key) == 1);
    }
  }
}
