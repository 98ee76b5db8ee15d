#include "config/scene.hpp"

#include "core/enum_names.hpp"

namespace thermocell::config {

constexpr std::string_view kPlantedDefectShapeNames[] = {"circle", "square"};

std::string_view to_string(PlantedDefect::Shape shape) {
  return name_at(kPlantedDefectShapeNames, shape);
}

constexpr std::string_view kPlantedDefectKindNames[] = {"air_gap", "ptfe_film", "release_film", "aluminium_foil"};

std::string_view to_string(PlantedDefect::Kind kind) {
  return name_at(kPlantedDefectKindNames, kind);
}

double default_thickness_mm(PlantedDefect::Kind kind) {
  switch (kind) {
    case PlantedDefect::Kind::AirGap: return 0.05;
    case PlantedDefect::Kind::PtfeFilm: return 0.1;
    case PlantedDefect::Kind::ReleaseFilm: return 0.05;
    case PlantedDefect::Kind::AluminiumFoil: return 0.02;
  }
  return 0.05;
}

double thickness_mm(const PlantedDefect& defect) {
  return defect.thickness_mm > 0 ? defect.thickness_mm : default_thickness_mm(defect.kind);
}

}  // namespace thermocell::config
