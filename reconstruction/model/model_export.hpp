#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "reconstruction/mesh/mesh.hpp"
#include "reconstruction/mesh/mesh_io.hpp"
#include "reconstruction/mesh/overlay.hpp"
#include "reconstruction/model/texture.hpp"

namespace thermocell {

// A layer's colour map and how evenly it is stitched, for the report and the page.
struct LayerLegend {
  double frequency_hz = 0;
  double depth_mm = 0;
  double range_deg = 0;   // the colours span -range..+range of phase contrast
  double noise_deg = 0;   // robust sigma of the contrast
  // Median |contrast step| across edges between two fields' vertices, and between
  // neighbours of one field: a seam shows where the first stands above the second.
  double seam_step_deg = 0;
  double neighbour_step_deg = 0;
  std::size_t border_edges = 0;
};

struct ModelFiles {
  std::vector<std::filesystem::path> layers;  // layers_<depth>mm.ply
  std::filesystem::path vrml;                  // model.wrl
  std::filesystem::path glb;                   // model.glb
  std::filesystem::path coverage;              // coverage.ply
  std::vector<std::filesystem::path> overviews;  // overview_<depth>mm.png, per layer (overview.hpp)
  std::vector<LayerLegend> legends;            // per layer, in the layers' order
};

// Contrast in degrees, blue below the background, red above, white where sound.
// The range is the noise's, +-kContrastRangeSigma robust sigma (at least 0.05 deg):
// a vertex at the detector's 5 sigma threshold is half saturated, noise stays a pale
// tint, and the same colour means the same significance on every layer and job.
constexpr double kContrastRangeSigma = 10;
ColorMap contrast_colors(double sigma_deg);

// A layer's phase as the model files and the live page show it: its contrast in
// degrees (phase_contrast with the detector's background radius), the noise, the
// map that noise sets, and each vertex's colour.
struct ContrastColoring {
  std::vector<float> contrast_deg;
  double noise_deg = 0;
  ColorMap map;
  std::vector<Rgb> colors;
};
ContrastColoring color_by_contrast(const Mesh& mesh, const std::vector<float>& phase_rad);

// Writes the thermo-tomography model into `dir` (ARCHITECTURE.md "Job directory",
// model/): one PLY per layer with amplitude and phase scalars and phase colours,
// all layers in model.wrl and model.glb, and coverage.ply (fields_seen per vertex,
// unseen vertices red). Each layer is coloured by its phase contrast against the
// defect detector's local background (phase_contrast), in degrees on a symmetric
// range set by its noise, written into each file as its legend with the depth.
// The plan's CAD overlays go into model.glb (write_glb).
// Each layer's overview picture, for print, circles and numbers `defects`.
ModelFiles write_model(const std::filesystem::path& dir, const Mesh& mesh, const TexturedModel& model,
                       const std::vector<TomographyLayer>& layers, const std::vector<Overlay>& overlays = {},
                       const std::vector<Defect>& defects = {});

}  // namespace thermocell
