#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "config/plan.hpp"
#include "config/scene.hpp"

// A certified reference standard (`format: thermocell-standard-v1`): the block an
// inspection cell is verified on before production (MIL-HDBK-1823A's system check,
// NAS 410 / EN 4179 practice): its identity and validity, its part and material,
// its inserts as the certificate measured them, and the tolerances a verification
// holds the cell's findings to.
namespace thermocell::config {

struct StandardTolerances {
  double position_mm = 2;  // a found insert's centroid within this of its certified centre
  // Its depth within the larger of these: an absolute floor and a share of the depth.
  double depth_mm = 0.3;
  double depth_pct = 25;
  double depth_bound_mm(double depth) const;
};

struct StandardCertificate {
  std::filesystem::path file;
  std::string id;
  std::string issuer;
  std::string date;    // of the certificate, YYYY-MM-DD
  std::string expiry;  // last day it is valid, YYYY-MM-DD
  PartConfig part;
  ThermalMaterial material;
  // Planted defects as the certificate measured them: centre on the surface in part
  // coordinates, size, depth to the insert's top face, kind.
  std::vector<PlantedDefect> inserts;
  StandardTolerances tolerances;
  void check() const;  // the key table's ranges and rules (config::check_keys); throws Error
};

// Throws ConfigError naming file, line and key.
StandardCertificate load_standard(const std::filesystem::path& file);

}  // namespace thermocell::config
