#include "reconstruction/mesh/mesh.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <stdexcept>
#include <unordered_map>

namespace thermocell {

void compute_normals(Mesh& mesh) {
  std::vector<Eigen::Vector3d> sums(mesh.vertices.size(), Eigen::Vector3d::Zero());
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[t[0]].cast<double>();
    const Eigen::Vector3d b = mesh.vertices[t[1]].cast<double>();
    const Eigen::Vector3d c = mesh.vertices[t[2]].cast<double>();
    const Eigen::Vector3d n = (b - a).cross(c - a);  // length = twice the area
    for (const auto v : t) sums[v] += n;
  }
  mesh.normals.resize(mesh.vertices.size());
  for (std::size_t i = 0; i < sums.size(); ++i) {
    const double length = sums[i].norm();
    mesh.normals[i] = length > 0 ? Eigen::Vector3f((sums[i] / length).cast<float>()) : Eigen::Vector3f::UnitZ();
  }
}

std::vector<std::uint32_t> weld_vertices(Mesh& mesh, float tolerance_mm) {
  // Hash on a grid of the tolerance; look in the 27 neighbouring cells.
  const float cell = std::max(tolerance_mm, 1e-6f);
  const auto key = [&](long x, long y, long z) {
    return (static_cast<std::uint64_t>(x & 0x1FFFFF) << 42) | (static_cast<std::uint64_t>(y & 0x1FFFFF) << 21) |
           static_cast<std::uint64_t>(z & 0x1FFFFF);
  };
  std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> grid;
  std::vector<Eigen::Vector3f> kept;
  std::vector<std::uint32_t> remap(mesh.vertices.size());
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Eigen::Vector3f& p = mesh.vertices[i];
    const long cx = std::lround(std::floor(p.x() / cell)), cy = std::lround(std::floor(p.y() / cell)),
               cz = std::lround(std::floor(p.z() / cell));
    std::int64_t found = -1;
    for (long dx = -1; dx <= 1 && found < 0; ++dx) {
      for (long dy = -1; dy <= 1 && found < 0; ++dy) {
        for (long dz = -1; dz <= 1 && found < 0; ++dz) {
          const auto it = grid.find(key(cx + dx, cy + dy, cz + dz));
          if (it == grid.end()) continue;
          for (const auto k : it->second) {
            if ((kept[k] - p).norm() <= tolerance_mm) {
              found = k;
              break;
            }
          }
        }
      }
    }
    if (found < 0) {
      found = static_cast<std::int64_t>(kept.size());
      kept.push_back(p);
      grid[key(cx, cy, cz)].push_back(static_cast<std::uint32_t>(found));
    }
    remap[i] = static_cast<std::uint32_t>(found);
  }
  std::vector<std::array<std::uint32_t, 3>> triangles;
  for (const auto& t : mesh.triangles) {
    const std::array<std::uint32_t, 3> w{remap[t[0]], remap[t[1]], remap[t[2]]};
    if (w[0] != w[1] && w[1] != w[2] && w[0] != w[2]) triangles.push_back(w);
  }
  mesh.vertices = std::move(kept);
  mesh.triangles = std::move(triangles);
  compute_normals(mesh);
  return remap;
}

VertexAdjacency vertex_adjacency(const Mesh& mesh) {
  std::vector<std::vector<std::uint32_t>> lists(mesh.vertices.size());
  for (const auto& t : mesh.triangles) {
    for (int e = 0; e < 3; ++e) {
      lists[t[e]].push_back(t[(e + 1) % 3]);
      lists[t[(e + 1) % 3]].push_back(t[e]);
    }
  }
  VertexAdjacency out;
  out.offsets.reserve(lists.size() + 1);
  out.offsets.push_back(0);
  for (auto& l : lists) {
    std::sort(l.begin(), l.end());
    l.erase(std::unique(l.begin(), l.end()), l.end());
    out.neighbours.insert(out.neighbours.end(), l.begin(), l.end());
    out.offsets.push_back(static_cast<std::uint32_t>(out.neighbours.size()));
  }
  return out;
}

std::vector<float> vertex_areas(const Mesh& mesh) {
  std::vector<float> areas(mesh.vertices.size(), 0.0f);
  for (const auto& t : mesh.triangles) {
    const float a = 0.5f * (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]).norm();
    for (const auto v : t) areas[v] += a / 3.0f;
  }
  return areas;
}

namespace {

// A grid surface of (nu + 1) x (nv + 1) vertices through `point(i, j)`, two
// triangles per cell, wound so that the normals face +z at the crest.
template <class Point>
Mesh grid_mesh(int nu, int nv, Point&& point) {
  if (nu < 1 || nv < 1) throw std::invalid_argument("mesh generator: the part is smaller than one grid step");
  if (static_cast<double>(nu + 1) * (nv + 1) > 4e9) throw std::invalid_argument("mesh generator: too many vertices");
  Mesh mesh;
  mesh.vertices.reserve(static_cast<std::size_t>(nu + 1) * (nv + 1));
  for (int j = 0; j <= nv; ++j) {
    for (int i = 0; i <= nu; ++i) mesh.vertices.push_back(point(i, j).template cast<float>());
  }
  const auto index = [&](int i, int j) { return static_cast<std::uint32_t>(j * (nu + 1) + i); };
  for (int j = 0; j < nv; ++j) {
    for (int i = 0; i < nu; ++i) {
      mesh.triangles.push_back({index(i, j), index(i + 1, j), index(i + 1, j + 1)});
      mesh.triangles.push_back({index(i, j), index(i + 1, j + 1), index(i, j + 1)});
    }
  }
  compute_normals(mesh);
  return mesh;
}

int steps(double length, double spacing) { return std::max(1, static_cast<int>(std::lround(length / spacing))); }

}  // namespace

Mesh make_flat_plate(double length_mm, double width_mm, double spacing_mm) {
  const int nu = steps(length_mm, spacing_mm), nv = steps(width_mm, spacing_mm);
  return grid_mesh(nu, nv, [&](int i, int j) {
    return Eigen::Vector3d(-length_mm / 2 + length_mm * i / nu, -width_mm / 2 + width_mm * j / nv, 0);
  });
}

Mesh make_cylinder_sector(double radius_mm, double arc_length_mm, double width_mm, double spacing_mm) {
  const int nu = steps(arc_length_mm, spacing_mm), nv = steps(width_mm, spacing_mm);
  return grid_mesh(nu, nv, [&](int i, int j) {
    const double theta = (-arc_length_mm / 2 + arc_length_mm * i / nu) / radius_mm;
    return Eigen::Vector3d(radius_mm * std::sin(theta), -width_mm / 2 + width_mm * j / nv,
                           radius_mm * std::cos(theta) - radius_mm);
  });
}

Mesh make_dome_sector(double radius_mm, double arc_diameter_mm, double spacing_mm) {
  // A square patch in the azimuthal-equidistant plane: the distance from the apex
  // on the sphere equals the distance in the plane, so the spacing holds near the
  // apex; the patch's sides are the arc diameter.
  const int n = steps(arc_diameter_mm, spacing_mm);
  const double half = arc_diameter_mm / 2;
  return grid_mesh(n, n, [&](int i, int j) {
    const double x = -half + arc_diameter_mm * i / n, y = -half + arc_diameter_mm * j / n;
    const double polar = std::hypot(x, y) / radius_mm;
    const double azimuth = std::atan2(y, x);
    return Eigen::Vector3d(radius_mm * std::sin(polar) * std::cos(azimuth), radius_mm * std::sin(polar) * std::sin(azimuth),
                           radius_mm * std::cos(polar) - radius_mm);
  });
}

}  // namespace thermocell
