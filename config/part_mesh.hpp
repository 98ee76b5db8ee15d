#pragma once

#include "config/plan.hpp"
#include "reconstruction/mesh.hpp"

namespace thermocell::config {

// The part's surface mesh: the parametric shape of `part`, or its mesh file
// (welded, with normals). Throws Error naming the file when it cannot be read.
Mesh build_part_mesh(const PartConfig& part);

}  // namespace thermocell::config
