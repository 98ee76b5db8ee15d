#pragma once

#include "config/plan.hpp"
#include "reconstruction/mesh/mesh.hpp"

namespace thermocell::config {

// The part's surface mesh: the parametric shape of `part`, its mesh file (welded,
// with normals), or its STEP or IGES file tessellated (reconstruction/mesh/cad_import.hpp).
// Throws naming the file when it cannot be read.
Mesh build_part_mesh(const PartConfig& part);

}  // namespace thermocell::config
