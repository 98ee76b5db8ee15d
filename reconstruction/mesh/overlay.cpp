#include "reconstruction/mesh/overlay.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace thermocell {
namespace {

using nlohmann::json;

[[noreturn]] void fail(const std::filesystem::path& file, const std::string& where, const std::string& problem) {
  throw std::runtime_error(file.string() + ": " + where + (where.empty() ? "" : ": ") + problem);
}

Eigen::Vector3d point_of(const std::filesystem::path& file, const std::string& where, const json& p) {
  if (!p.is_array() || p.size() != 3) fail(file, where, "expected [x, y, z] in mm, got " + p.dump().substr(0, 80));
  Eigen::Vector3d out;
  for (int k = 0; k < 3; ++k) {
    const json& c = p[static_cast<std::size_t>(k)];
    if (!c.is_number() || !std::isfinite(c.get<double>())) fail(file, where, "expected finite numbers, got " + c.dump());
    out[k] = c.get<double>();
  }
  return out;
}

// The glTF JSON holds the names: nlohmann refuses to write text that is not UTF-8.
std::string utf8_name(const std::filesystem::path& file, const std::string& where, const std::string& name) {
  try {
    (void)json(name).dump();
  } catch (const json::exception&) {
    fail(file, where, "the name is not valid UTF-8");
  }
  return name;
}

void check_not_empty(const Overlay& o) {
  if (o.polylines.empty() && o.points.empty()) fail(o.file, "", "holds no line and no point");
}

Overlay read_json(const std::filesystem::path& file, std::istream& in) {
  const json doc = json::parse(in, nullptr, false);
  if (doc.is_discarded() || !doc.is_object()) fail(file, "", "not a JSON object (or not valid JSON / UTF-8)");
  if (doc.value("format", "") != "thermocell-overlay-v1") fail(file, "format", "expected \"thermocell-overlay-v1\"");
  Overlay o;
  o.file = file;
  o.name = doc.contains("name") && doc["name"].is_string() ? doc["name"].get<std::string>() : file.stem().string();
  const auto list = [&](const char* key) -> const json& {
    static const json kEmpty = json::array();
    if (!doc.contains(key)) return kEmpty;
    if (!doc[key].is_array()) fail(file, key, "expected a list");
    return doc[key];
  };
  const json& lines = list("polylines");
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string where = "polylines[" + std::to_string(i) + "]";
    const json& l = lines[i];
    if (!l.is_object() || !l.contains("points") || !l["points"].is_array()) fail(file, where, "expected {\"name\", \"points\"}");
    OverlayPolyline line;
    line.name = l.contains("name") && l["name"].is_string() ? l["name"].get<std::string>() : "line " + std::to_string(i + 1);
    for (std::size_t j = 0; j < l["points"].size(); ++j) {
      line.points.push_back(point_of(file, where + ".points[" + std::to_string(j) + "]", l["points"][j]));
    }
    if (line.points.size() < 2) fail(file, where, "a line needs at least two points");
    o.polylines.push_back(std::move(line));
  }
  const json& points = list("points");
  for (std::size_t i = 0; i < points.size(); ++i) {
    const std::string where = "points[" + std::to_string(i) + "]";
    const json& p = points[i];
    if (!p.is_object() || !p.contains("at")) fail(file, where, "expected {\"name\", \"at\"}");
    const std::string name = p.contains("name") && p["name"].is_string() ? p["name"].get<std::string>() : "point " + std::to_string(i + 1);
    o.points.push_back({name, point_of(file, where + ".at", p["at"])});
  }
  return o;
}

Overlay read_csv(const std::filesystem::path& file, std::istream& in) {
  Overlay o;
  o.file = file;
  o.name = file.stem().string();
  std::string text;
  for (int number = 1; std::getline(in, text); ++number) {
    if (!text.empty() && text.back() == '\r') text.pop_back();
    const std::string where = "line " + std::to_string(number);
    const auto first = text.find_first_not_of(" \t");
    if (first == std::string::npos || text[first] == '#') continue;
    std::vector<std::string> cells;
    std::stringstream row(text);
    for (std::string cell; std::getline(row, cell, ',');) cells.push_back(cell);
    if (number == 1 && !cells.empty() && cells[0].rfind("kind", 0) == 0) continue;  // the header
    if (cells.size() != 5) fail(file, where, "expected kind,name,x,y,z, got " + std::to_string(cells.size()) + " columns");
    Eigen::Vector3d p;
    for (int k = 0; k < 3; ++k) {
      const std::string& c = cells[static_cast<std::size_t>(2 + k)];
      std::size_t used = 0;
      double value = 0;
      try {
        value = std::stod(c, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used == 0 || c.find_first_not_of(" \t", used) != std::string::npos || !std::isfinite(value)) {
        fail(file, where, "column " + std::to_string(3 + k) + ": expected a finite number in mm, got '" + c.substr(0, 40) + "'");
      }
      p[k] = value;
    }
    const std::string name = utf8_name(file, where, cells[1]);
    if (cells[0] == "point") {
      o.points.push_back({name, p});
    } else if (cells[0] == "line") {
      if (o.polylines.empty() || o.polylines.back().name != name) o.polylines.push_back({name, {}});
      o.polylines.back().points.push_back(p);
    } else {
      fail(file, where, "kind '" + cells[0].substr(0, 20) + "': expected line or point");
    }
  }
  for (const OverlayPolyline& l : o.polylines) {
    if (l.points.size() < 2) fail(file, "line '" + l.name + "'", "a line needs at least two points (its rows one after the other)");
  }
  return o;
}

}  // namespace

Overlay load_overlay(const std::filesystem::path& file) {
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext != ".json" && ext != ".csv") fail(file, "", "expected a .json or .csv overlay, got '" + ext + "'");
  std::ifstream in(file, std::ios::binary);
  if (!in) fail(file, "", "cannot be read");
  Overlay o = ext == ".json" ? read_json(file, in) : read_csv(file, in);
  o.name = utf8_name(file, "name", o.name);
  check_not_empty(o);
  return o;
}

}  // namespace thermocell
