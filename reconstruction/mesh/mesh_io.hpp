#pragma once

#include <cmath>
#include <filesystem>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "reconstruction/mesh/mesh.hpp"
#include "reconstruction/mesh/overlay.hpp"

// Mesh files: STL (binary and ASCII, welded on load), PLY (ASCII and binary
// little-endian, per-vertex properties), and the exports that CAD and viewers
// open: PLY with scalars and colours, VRML97 (the thesis imported VRML into
// CATIA), binary glTF 2.0 with one node per layer. Errors throw
// std::runtime_error naming the file and what is wrong where.
namespace thermocell {

struct LoadedMesh {
  Mesh mesh;
  std::map<std::string, std::vector<float>> vertex_properties;  // PLY properties other than x y z nx ny nz
};

// By extension (.stl / .ply); STL corners are welded at 1e-4 mm and normals computed.
LoadedMesh load_mesh(const std::filesystem::path& file);
// The same from the file's bytes (`extension` ".stl" or ".ply"); `file` names it in errors.
LoadedMesh load_mesh_data(const std::string& data, std::string_view extension, const std::filesystem::path& file);

using Rgb = std::array<std::uint8_t, 3>;

// A colour map from a scalar range; values outside clamp, NaN (no data) is grey.
struct ColorMap {
  enum class Kind {
    Sequential,  // dark blue -> teal -> green -> yellow: a quantity from low to high
    Diverging,   // blue -> white -> red about the middle: a signed contrast, white where sound
  };
  float min = 0;
  float max = 1;
  Kind kind = Kind::Sequential;
  std::string name = "viridis-like";
  std::string unit;  // of min and max, for the legend
  Rgb operator()(float value) const;
};

// One exported layer: the surface (vertex positions may differ per layer, the
// triangles are the mesh's) and its scalar.
struct ExportLayer {
  std::string name;          // e.g. "phase_0.1Hz_depth_1.13mm"
  std::vector<Eigen::Vector3f> positions;
  std::string scalar_name;   // e.g. "phase_rad"
  std::vector<float> scalar;  // NaN where no field saw the vertex
  ColorMap colors;
  double depth_mm = NAN;  // the layer's depth, for the legend
};

// Binary PLY with x y z nx ny nz, the named float scalars, red green blue.
void write_ply(const std::filesystem::path& file, const Mesh& mesh, const std::vector<Eigen::Vector3f>& positions,
               const std::map<std::string, std::vector<float>>& scalars, const std::vector<Rgb>& colors,
               const std::vector<std::string>& comments);
void write_vrml(const std::filesystem::path& file, const Mesh& mesh, const std::vector<ExportLayer>& layers);
// CAD overlays (overlay.hpp) go in as one node each, named "overlay: NAME": its
// polylines as a LINES primitive, its points as a POINTS primitive, in one colour.
void write_glb(const std::filesystem::path& file, const Mesh& mesh, const std::vector<ExportLayer>& layers,
               const std::vector<Overlay>& overlays = {});

}  // namespace thermocell
