#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <vector>

// Triangle meshes of the inspected part, in part coordinates (mm). Vertices are
// float: 1.6 million of them (the thesis' fuselage panel) take 20 MB, and float
// resolves 0.1 um at 2 m.
namespace thermocell {

struct Mesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3f> normals;  // per vertex, unit, outward (towards the camera side)
  std::vector<std::array<std::uint32_t, 3>> triangles;

  std::size_t vertex_count() const { return vertices.size(); }
};

// Area-weighted vertex normals, oriented by the triangles' winding.
void compute_normals(Mesh& mesh);

// Merges vertices closer than `tolerance_mm` (STL stores each triangle's corners
// separately) and drops triangles that collapse. Returns each old vertex's new index.
std::vector<std::uint32_t> weld_vertices(Mesh& mesh, float tolerance_mm);

// An undirected edge between two vertices as one key: (a, b) and (b, a) alike.
inline std::uint64_t edge_key(std::uint32_t a, std::uint32_t b) {
  return a < b ? (static_cast<std::uint64_t>(a) << 32) | b : (static_cast<std::uint64_t>(b) << 32) | a;
}

// Vertex neighbours over the triangle edges, in compressed rows.
struct VertexAdjacency {
  std::vector<std::uint32_t> offsets;  // vertex_count + 1
  std::vector<std::uint32_t> neighbours;
};
VertexAdjacency vertex_adjacency(const Mesh& mesh);

// A third of the area of the triangles around each vertex (mm^2).
std::vector<float> vertex_areas(const Mesh& mesh);

// Parametric parts (ARCHITECTURE.md "Reference values"), outward normals +z at the
// crest: a plate of length x width at z = 0; a cylinder sector with its axis along y
// through (0, 0, -radius), arc length along x; a dome: the square patch of a sphere
// around its apex at the origin whose sides measure the arc diameter along the
// surface. Spacing is the grid step on the surface.
Mesh make_flat_plate(double length_mm, double width_mm, double spacing_mm);
Mesh make_cylinder_sector(double radius_mm, double arc_length_mm, double width_mm, double spacing_mm);
Mesh make_dome_sector(double radius_mm, double arc_diameter_mm, double spacing_mm);

}  // namespace thermocell
