#include "config/scene.hpp"

namespace thermocell::config {

std::string_view to_string(PlantedDefect::Shape shape) {
  switch (shape) {
    case PlantedDefect::Shape::Circle: return "circle";
    case PlantedDefect::Shape::Square: return "square";
  }
  return "unknown";
}

std::string_view to_string(PlantedDefect::Kind kind) {
  switch (kind) {
    case PlantedDefect::Kind::AirGap: return "air_gap";
    case PlantedDefect::Kind::PtfeFilm: return "ptfe_film";
    case PlantedDefect::Kind::ReleaseFilm: return "release_film";
    case PlantedDefect::Kind::AluminiumFoil: return "aluminium_foil";
  }
  return "unknown";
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
