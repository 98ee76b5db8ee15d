#include "config/pod_capability.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>

#include "core/error.hpp"

namespace thermocell::config {
namespace {

using nlohmann::json;

const json& member(const json& object, const char* key, const std::string& where, const std::filesystem::path& file) {
  if (!object.is_object() || !object.contains(key))
    throw Error(fmt::format("{}: {}: no member '{}'", file.string(), where, key));
  return object[key];
}

double number(const json& value, const std::string& where, const std::filesystem::path& file) {
  if (!value.is_number()) throw Error(fmt::format("{}: {}: not a number", file.string(), where));
  return value.get<double>();
}

// A count or a seed: a whole number, not negative, within what a 64-bit count holds.
std::uint64_t count(const json& value, const std::string& where, const std::filesystem::path& file) {
  const double v = number(value, where, file);
  if (v < 0 || v != std::floor(v) || v > 9e18)
    throw Error(fmt::format("{}: {}: not a whole number of at least 0", file.string(), where));
  return static_cast<std::uint64_t>(v);
}

std::optional<double> optional_number(const json& object, const char* key, const std::string& where,
                                      const std::filesystem::path& file) {
  const json& value = member(object, key, where, file);
  if (value.is_null()) return std::nullopt;
  return number(value, where + "." + key, file);
}

}  // namespace

const PodBand* PodCapability::band(std::string_view kind, double depth_mm) const {
  for (const PodBand& b : bands) {
    if (b.kind == kind && depth_mm >= b.depth_from_mm && depth_mm < b.depth_to_mm) return &b;
  }
  return nullptr;
}

PodCapability load_pod_capability(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw Error(file.string() + ": cannot be read");
  const json doc = json::parse(in, nullptr, false);
  if (doc.is_discarded()) throw Error(file.string() + ": not JSON");
  if (!doc.is_object() || doc.value("format", "") != "thermocell-pod-v1") {
    throw Error(file.string() + ": not a POD study (format must be thermocell-pod-v1)");
  }
  PodCapability c;
  c.file = file;
  const json& study = member(doc, "study", "the study", file);
  const json& date = member(study, "date", "study", file);
  if (!date.is_string()) throw Error(file.string() + ": study.date: not a string");
  c.date = date.get<std::string>();
  c.seed = count(member(study, "seed", "study", file), "study.seed", file);
  c.inserts_per_kind = static_cast<int>(std::min<std::uint64_t>(
      count(member(study, "inserts_per_kind", "study", file), "study.inserts_per_kind", file), 1u << 30));
  if (const json& scene = member(study, "scene", "study", file); scene.is_string()) c.scene = scene.get<std::string>();
  const json& false_calls = member(doc, "false_calls", "the study", file);
  c.false_calls_per_m2 = number(member(false_calls, "per_m2", "false_calls", file), "false_calls.per_m2", file);
  c.sound_area_m2 =
      number(member(false_calls, "sound_area_m2", "false_calls", file), "false_calls.sound_area_m2", file);
  const json& bands = member(doc, "bands", "the study", file);
  if (!bands.is_array()) throw Error(file.string() + ": bands: not a list");
  for (std::size_t i = 0; i < bands.size(); ++i) {
    const std::string where = fmt::format("bands[{}]", i);
    const json& b = bands[i];
    PodBand band;
    const json& kind = member(b, "kind", where, file);
    if (!kind.is_string()) throw Error(fmt::format("{}: {}.kind: not a string", file.string(), where));
    band.kind = kind.get<std::string>();
    const json& depth = member(b, "depth_mm", where, file);
    if (!depth.is_array() || depth.size() != 2)
      throw Error(fmt::format("{}: {}.depth_mm: not [from, to]", file.string(), where));
    band.depth_from_mm = number(depth[0], where + ".depth_mm", file);
    band.depth_to_mm = number(depth[1], where + ".depth_mm", file);
    const json& hit_miss = member(b, "hit_miss", where, file);
    band.n = count(member(hit_miss, "n", where + ".hit_miss", file), where + ".hit_miss.n", file);
    band.a90_mm = optional_number(hit_miss, "a90_mm", where + ".hit_miss", file);
    band.a90_95_mm = optional_number(hit_miss, "a90_95_mm", where + ".hit_miss", file);
    if (hit_miss.contains("problem") && hit_miss["problem"].is_string())
      band.problem = hit_miss["problem"].get<std::string>();
    if (hit_miss.contains("a90_95_method") && hit_miss["a90_95_method"].is_string()) {
      band.method = hit_miss["a90_95_method"].get<std::string>();
    }
    band.ahat_a90_95_mm = optional_number(member(b, "ahat_vs_a", where, file), "a90_95_mm", where + ".ahat_vs_a", file);
    if (b.contains("plots") && b["plots"].is_array()) {
      for (const json& p : b["plots"]) {
        if (p.is_string()) band.plots.push_back(file.parent_path() / p.get<std::string>());
      }
    }
    c.bands.push_back(std::move(band));
  }
  return c;
}

}  // namespace thermocell::config
