#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "reconstruction/mesh.hpp"
#include "reconstruction/overlay.hpp"
#include "reconstruction/texture.hpp"

namespace thermocell {

struct ModelFiles {
  std::vector<std::filesystem::path> layers;  // layers_<depth>mm.ply
  std::filesystem::path vrml;                  // model.wrl
  std::filesystem::path glb;                   // model.glb
  std::filesystem::path coverage;              // coverage.ply
};

// Writes the thermo-tomography model into `dir` (ARCHITECTURE.md "Job directory",
// model/): one PLY per layer with amplitude and phase scalars and phase colours,
// all layers in model.wrl and model.glb, and coverage.ply (fields_seen per vertex,
// unseen vertices red). Colour ranges are the 2nd-98th percentile of each layer's
// phase, written into each file as its legend.
// The plan's CAD overlays go into model.glb (write_glb).
ModelFiles write_model(const std::filesystem::path& dir, const Mesh& mesh, const TexturedModel& model,
                       const std::vector<TomographyLayer>& layers, const std::vector<Overlay>& overlays = {});

}  // namespace thermocell
