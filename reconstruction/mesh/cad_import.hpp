#pragma once

#include <filesystem>

#include "reconstruction/mesh/mesh.hpp"

// Parts from CAD: STEP (ISO 10303-21, AP203/AP214/AP242) and IGES files read and
// tessellated through OpenCASCADE. The readers convert the file's length unit to
// millimetres. Each face is meshed to the chordal tolerance (the largest distance
// of a triangle from its surface), then triangles are halved along their longest
// edge until no edge is longer than twice the vertex spacing (which leaves about
// the mean edge of a square grid of that spacing), the new vertices placed on the
// face's surface (the texturing works per vertex, so the spacing is the model's
// resolution). Faces are welded along their shared edges, and the
// triangles' winding is made consistent over each connected sheet, the sheet
// keeping the orientation that most of its area had in the CAD file.
namespace thermocell {

struct CadTessellation {
  double chordal_tolerance_mm = 0.05;
  double angular_tolerance_rad = 0.5;
  double vertex_spacing_mm = 2;  // the longest edge is twice it; 0: as OpenCASCADE meshes it
};

// By extension: .step / .stp, .iges / .igs (any case). Throws std::runtime_error
// naming the file and, where the reader says, the entity ("#12 (ADVANCED_FACE)").
Mesh load_cad_mesh(const std::filesystem::path& file, const CadTessellation& tessellation = {});

bool is_cad_file(const std::filesystem::path& file);

}  // namespace thermocell
