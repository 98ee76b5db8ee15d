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
    case PlantedDefect::Kind::AluminiumFoil: return "aluminium_foil";
  }
  return "unknown";
}

}  // namespace thermocell::config
