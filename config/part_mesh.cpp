#include "config/part_mesh.hpp"

#include "reconstruction/mesh/cad_import.hpp"
#include "reconstruction/mesh/mesh_io.hpp"

namespace thermocell::config {

Mesh build_part_mesh(const PartConfig& part) {
  switch (part.kind) {
    case PartConfig::Kind::FlatPlate: return make_flat_plate(part.length_mm, part.width_mm, part.vertex_spacing_mm);
    case PartConfig::Kind::CylinderSector:
      return make_cylinder_sector(part.radius_mm, part.length_mm, part.width_mm, part.vertex_spacing_mm);
    case PartConfig::Kind::DomeSector: return make_dome_sector(part.radius_mm, part.length_mm, part.vertex_spacing_mm);
    case PartConfig::Kind::MeshFile: break;
  }
  if (is_cad_file(part.mesh_file)) return load_cad_mesh(part.mesh_file, part.tessellation);
  return load_mesh(part.mesh_file).mesh;
}

}  // namespace thermocell::config
