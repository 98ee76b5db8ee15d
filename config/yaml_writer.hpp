#pragma once

#include <yaml-cpp/yaml.h>

#include <filesystem>

namespace thermocell::config {

// Writes the emitter's document under a temporary name, then renames it over
// `file`, so a reader never sees half a file. Throws Error naming the file.
void write_yaml_atomically(const std::filesystem::path& file, const YAML::Emitter& out);

// KUKA frames and points are written to 1 um and 1e-4 deg: what the KRC shows,
// and no float noise ("-0", "1e-13") in a file people read.
double round_to(double value, double step);

}  // namespace thermocell::config
