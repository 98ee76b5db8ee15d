#include "reconstruction/model_export.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "reconstruction/mesh_io.hpp"

namespace thermocell {
namespace fs = std::filesystem;

namespace {

ColorMap phase_colors(const std::vector<float>& phase) {
  std::vector<float> finite;
  for (float p : phase) {
    if (std::isfinite(p)) finite.push_back(p);
  }
  ColorMap map;
  if (finite.empty()) return map;
  const auto at = [&](double q) {
    auto it = finite.begin() + static_cast<std::ptrdiff_t>(q * static_cast<double>(finite.size() - 1));
    std::nth_element(finite.begin(), it, finite.end());
    return *it;
  };
  map.min = at(0.02);
  map.max = at(0.98);
  if (map.max <= map.min) map.max = map.min + 1e-3f;
  return map;
}

std::string layer_name(const TomographyLayer& layer) {
  std::ostringstream s;
  s.precision(2);
  s << std::fixed << "phase_" << layer.frequency_hz << "Hz_depth_" << layer.depth_mm << "mm";
  std::string name = s.str();
  std::replace(name.begin(), name.end(), '.', 'p');  // VRML DEF names may not hold dots
  return name;
}

}  // namespace

ModelFiles write_model(const fs::path& dir, const Mesh& mesh, const TexturedModel& model,
                       const std::vector<TomographyLayer>& layers, const std::vector<Overlay>& overlays) {
  fs::create_directories(dir);
  ModelFiles files;
  std::vector<ExportLayer> exports;
  for (const TomographyLayer& layer : layers) {
    ExportLayer e;
    e.name = layer_name(layer);
    e.positions = layer.positions;
    e.scalar_name = "phase_rad";
    e.scalar = layer.values->phase;
    e.colors = phase_colors(e.scalar);
    std::vector<Rgb> colors(e.scalar.size());
    for (std::size_t v = 0; v < colors.size(); ++v) colors[v] = e.colors(e.scalar[v]);
    std::ostringstream depth;
    depth.precision(2);
    depth << std::fixed << layer.depth_mm;
    const fs::path file = dir / ("layers_" + depth.str() + "mm.ply");
    std::ostringstream legend;
    legend << "legend phase_rad " << e.colors.min << " " << e.colors.max << " " << e.colors.name;
    write_ply(file, mesh, layer.positions, {{"amplitude", layer.values->amplitude}, {"phase_rad", layer.values->phase}},
              colors, {"thermocell thermo-tomography layer " + e.name, legend.str(), "grey: no field saw the vertex"});
    files.layers.push_back(file);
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
