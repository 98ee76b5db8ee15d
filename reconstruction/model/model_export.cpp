#include "reconstruction/model/model_export.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/durable_file.hpp"
#include "reconstruction/model/image_png.hpp"
#include "reconstruction/mesh/mesh_io.hpp"
#include "reconstruction/model/overview.hpp"

namespace thermocell {
namespace fs = std::filesystem;

namespace {

std::string layer_name(const TomographyLayer& layer) {
  std::ostringstream s;
  s.precision(2);
  s << std::fixed << "phase_" << layer.frequency_hz << "Hz_depth_" << layer.depth_mm << "mm";
  std::string name = s.str();
  std::replace(name.begin(), name.end(), '.', 'p');  // VRML DEF names may not hold dots
  return name;
}

}  // namespace

ColorMap contrast_colors(double sigma_deg) {
  ColorMap map;
  map.kind = ColorMap::Kind::Diverging;
  map.name = "diverging blue-white-red";
  map.unit = "deg";
  const auto range = static_cast<float>(std::max(kContrastRangeSigma * sigma_deg, 0.05));
  map.min = -range;
  map.max = range;
  return map;
}

ContrastColoring color_by_contrast(const Mesh& mesh, const std::vector<float>& phase_rad) {
  ContrastColoring c;
  c.contrast_deg = phase_contrast(mesh, phase_rad, DefectOptions{}.background_radius_mm);
  for (float& v : c.contrast_deg) v = static_cast<float>(v * 180 / M_PI);
  c.noise_deg = robust_sigma(c.contrast_deg).value_or(0);
  c.map = contrast_colors(c.noise_deg);
  c.colors.resize(c.contrast_deg.size());
  for (std::size_t v = 0; v < c.colors.size(); ++v) c.colors[v] = c.map(c.contrast_deg[v]);
  return c;
}

ModelFiles write_model(const fs::path& dir, const Mesh& mesh, const TexturedModel& model,
                       const std::vector<TomographyLayer>& layers, const std::vector<Overlay>& overlays,
                       const std::vector<Defect>& defects) {
  fs::create_directories(dir);
  ModelFiles files;
  std::vector<ExportLayer> exports;
  const Overview overview_view(mesh, 1600);
  for (const TomographyLayer& layer : layers) {
    ContrastColoring coloring = color_by_contrast(mesh, layer.values->phase);
    const SeamStep seam = seam_step(mesh, model.source_field(), coloring.contrast_deg);
    LayerLegend legend;
    legend.frequency_hz = layer.frequency_hz;
    legend.depth_mm = layer.depth_mm;
    legend.noise_deg = coloring.noise_deg;
    legend.seam_step_deg = seam.across_rad;  // the contrast is in degrees already
    legend.neighbour_step_deg = seam.within_rad;
    legend.border_edges = seam.border_edges;
    legend.range_deg = coloring.map.max;
    ExportLayer e;
    e.name = layer_name(layer);
    e.positions = layer.positions;
    e.scalar_name = "phase_contrast_deg";
    e.colors = coloring.map;
    e.depth_mm = layer.depth_mm;
    const std::vector<Rgb>& colors = coloring.colors;
    std::vector<float>& contrast_deg = coloring.contrast_deg;
    std::ostringstream depth;
    depth.precision(2);
    depth << std::fixed << layer.depth_mm;
    const fs::path file = dir / ("layers_" + depth.str() + "mm.ply");
    std::ostringstream legend_line;
    legend_line << "legend phase_contrast_deg " << e.colors.min << " " << e.colors.max << " " << e.colors.name << " depth_mm "
                << depth.str();
    write_ply(file, mesh, layer.positions,
              {{"amplitude", layer.values->amplitude}, {"phase_rad", layer.values->phase}, {"phase_contrast_deg", contrast_deg}},
              colors, {"thermocell thermo-tomography layer " + e.name, legend_line.str(), "grey: no field saw the vertex"});
    const fs::path overview = dir / ("overview_" + depth.str() + "mm.png");
    thermocell::write_atomically(overview, png_bytes(overview_view.render(colors, defects)));
    files.overviews.push_back(overview);
    e.scalar = std::move(contrast_deg);
    files.layers.push_back(file);
    files.legends.push_back(legend);
    exports.push_back(std::move(e));
  }
  files.vrml = dir / "model.wrl";
  write_vrml(files.vrml, mesh, exports);
  files.glb = dir / "model.glb";
  write_glb(files.glb, mesh, exports, overlays);

  std::vector<float> seen(mesh.vertices.size());
  std::vector<Rgb> colors(mesh.vertices.size());
  for (std::size_t v = 0; v < seen.size(); ++v) {
    seen[v] = model.fields_seen()[v];
    colors[v] = seen[v] == 0 ? Rgb{220, 30, 30} : (seen[v] == 1 ? Rgb{120, 200, 120} : Rgb{40, 140, 40});
  }
  files.coverage = dir / "coverage.ply";
  write_ply(files.coverage, mesh, mesh.vertices, {{"fields_seen", seen}}, colors,
            {"thermocell coverage: red unseen, light green one field, dark green overlap"});
  return files;
}

}  // namespace thermocell
