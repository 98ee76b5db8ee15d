#include "reconstruction/camera/projection.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

namespace thermocell {

MeshIndex::MeshIndex(const Mesh& mesh, float cell_mm) {
  Eigen::AlignedBox3f bounds;
  for (const auto& v : mesh.vertices) bounds.extend(v);
  if (cell_mm <= 0) {
    // Mean edge length from the surface area per vertex, 32 of them per cell side.
    double area = 0;
    for (const auto& t : mesh.triangles) {
      area += 0.5 * (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]).norm();
    }
    const double spacing = std::sqrt(2 * area / static_cast<double>(std::max<std::size_t>(1, mesh.triangles.size())));
    cell_mm = static_cast<float>(std::max(1.0, 32 * spacing));
  }
  // Cells on a regular grid over the bounds, numbered in the order a vertex or a
  // triangle first falls in them. The grid's slots are a dense array where it is
  // small enough (every real part: the 4 m fuselage has 24 000), a hash otherwise.
  const Eigen::Vector3f origin = bounds.min();
  const Eigen::Vector3f extent = bounds.isEmpty() ? Eigen::Vector3f::Zero() : Eigen::Vector3f(bounds.max() - origin);
  const Eigen::Array3f span = (extent / cell_mm).array().floor() + 1;
  const double grid_cells = static_cast<double>(span.x()) * span.y() * span.z();
  constexpr double kDenseGridCells = 16e6;
  const auto nx = static_cast<std::uint64_t>(span.x()), ny = static_cast<std::uint64_t>(span.y());
  const auto key_of = [&](const Eigen::Vector3f& p) {
    // Clamped: a triangle's centroid, rounded, may lie a hair outside the bounds.
    const Eigen::Array3f c = ((p - origin) / cell_mm).array().floor().max(0.0f).min(span - 1);
    return (static_cast<std::uint64_t>(c.z()) * ny + static_cast<std::uint64_t>(c.y())) * nx + static_cast<std::uint64_t>(c.x());
  };
  std::vector<std::uint32_t> dense;
  std::unordered_map<std::uint64_t, std::uint32_t> sparse;
  constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();
  if (grid_cells <= kDenseGridCells) dense.assign(static_cast<std::size_t>(grid_cells), kNone);
  const auto slot_of = [&](const Eigen::Vector3f& p) -> std::uint32_t {
    const std::uint64_t key = key_of(p);
    std::uint32_t& slot = dense.empty() ? sparse.try_emplace(key, kNone).first->second : dense[key];
    if (slot == kNone) {
      slot = static_cast<std::uint32_t>(cells_.size());
      cells_.emplace_back();
    }
    return slot;
  };
  // Two passes, counting first, so that each cell's lists are sized once.
  std::vector<std::uint32_t> vertex_cell(mesh.vertices.size()), triangle_cell(mesh.triangles.size());
  for (std::uint32_t v = 0; v < mesh.vertices.size(); ++v) vertex_cell[v] = slot_of(mesh.vertices[v]);
  for (std::uint32_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tri = mesh.triangles[t];
    triangle_cell[t] = slot_of((mesh.vertices[tri[0]] + mesh.vertices[tri[1]] + mesh.vertices[tri[2]]) / 3.0f);
  }
  std::vector<std::uint32_t> vertex_count(cells_.size(), 0), triangle_count(cells_.size(), 0);
  for (const auto c : vertex_cell) ++vertex_count[c];
  for (const auto c : triangle_cell) ++triangle_count[c];
  for (std::size_t c = 0; c < cells_.size(); ++c) {
    cells_[c].vertices.reserve(vertex_count[c]);
    cells_[c].triangles.reserve(triangle_count[c]);
  }
  for (std::uint32_t v = 0; v < mesh.vertices.size(); ++v) {
    Cell& c = cells_[vertex_cell[v]];
    c.vertices.push_back(v);
    c.box.extend(mesh.vertices[v]);
  }
  for (std::uint32_t t = 0; t < mesh.triangles.size(); ++t) {
    Cell& c = cells_[triangle_cell[t]];
    c.triangles.push_back(t);
    for (const auto v : mesh.triangles[t]) c.box.extend(mesh.vertices[v]);
  }
}

FieldProjector::FieldProjector(const Mesh& mesh, const MeshIndex& index)
    : mesh_(mesh), index_(index), stamp_(mesh.vertices.size(), 0), projected_(mesh.vertices.size()) {}

FieldProjector::Pass::Pass(const ViewCamera& camera)
    : intrinsics(camera.intrinsics),
      rotation(camera.cam_from_part.rotation_matrix()),
      translation(camera.cam_from_part.translation()),
      // Beyond about 1.5 x the image's half diagonal the polynomial lens model folds
      // back; such points are outside the view anyway.
      fold_limit(1.5 * std::hypot(camera.intrinsics.width_px / camera.intrinsics.fx,
                                  camera.intrinsics.height_px / camera.intrinsics.fy) / 2) {}

bool FieldProjector::project_vertex(const Pass& pass, std::uint32_t vertex) {
  if (stamp_[vertex] == pass_) return projected_[vertex].z() > 0;
  stamp_[vertex] = pass_;
  const Eigen::Vector3d x = pass.rotation * mesh_.vertices[vertex].cast<double>() + pass.translation;
  if (x.z() <= 1.0) {
    projected_[vertex] = Eigen::Vector3f(0, 0, -1);
    return false;
  }
  const Eigen::Vector2d n = x.head<2>() / x.z();
  if (n.squaredNorm() > pass.fold_limit * pass.fold_limit) {
    projected_[vertex] = Eigen::Vector3f(0, 0, -1);
    return false;
  }
  const Eigen::Vector2d uv = normalized_to_pixel(pass.intrinsics, distort_normalized(pass.intrinsics, n));
  projected_[vertex] = Eigen::Vector3f(static_cast<float>(uv.x()), static_cast<float>(uv.y()), static_cast<float>(x.z()));
  return true;
}

void FieldProjector::render_depth(const Pass& pass, const std::vector<std::uint32_t>& cells) {
  const int w = pass.intrinsics.width_px, h = pass.intrinsics.height_px;
  depth_.width = w;
  depth_.height = h;
  depth_.depth.assign(static_cast<std::size_t>(w) * h, std::numeric_limits<float>::infinity());
  for (const auto c : cells) {
    for (const auto t : index_.cells()[c].triangles) {
      const auto& tri = mesh_.triangles[t];
      if (!project_vertex(pass, tri[0]) || !project_vertex(pass, tri[1]) || !project_vertex(pass, tri[2])) continue;
      const Eigen::Vector3f& a = projected_[tri[0]];
      const Eigen::Vector3f& b = projected_[tri[1]];
      const Eigen::Vector3f& p = projected_[tri[2]];
      const int u0 = std::max(0, static_cast<int>(std::ceil(std::min({a.x(), b.x(), p.x()}))));
      const int u1 = std::min(w - 1, static_cast<int>(std::floor(std::max({a.x(), b.x(), p.x()}))));
      const int v0 = std::max(0, static_cast<int>(std::ceil(std::min({a.y(), b.y(), p.y()}))));
      const int v1 = std::min(h - 1, static_cast<int>(std::floor(std::max({a.y(), b.y(), p.y()}))));
      if (u0 > u1 || v0 > v1) continue;
      const float area = (b.x() - a.x()) * (p.y() - a.y()) - (b.y() - a.y()) * (p.x() - a.x());
      if (std::abs(area) < 1e-12f) continue;
      // Perspective-correct depth: 1/z is linear in the image.
      const float ia = 1 / a.z(), ib = 1 / b.z(), ip = 1 / p.z();
      const float inverse_area = 1 / area;
      // The barycentric weights are linear in u: stepped along each row.
      const float step_a = (b.y() - p.y()) * inverse_area, step_b = (p.y() - a.y()) * inverse_area;
      const auto fu0 = static_cast<float>(u0);
      for (int v = v0; v <= v1; ++v) {
        const auto fv = static_cast<float>(v);
        float wa = ((b.x() - fu0) * (p.y() - fv) - (b.y() - fv) * (p.x() - fu0)) * inverse_area;
        float wb = ((p.x() - fu0) * (a.y() - fv) - (p.y() - fv) * (a.x() - fu0)) * inverse_area;
        float* row = depth_.depth.data() + static_cast<std::size_t>(v) * w;
        for (int u = u0; u <= u1; ++u, wa += step_a, wb += step_b) {
          const float wp = 1 - wa - wb;
          if (wa < -1e-5f || wb < -1e-5f || wp < -1e-5f) continue;
          const float z = 1 / (wa * ia + wb * ib + wp * ip);
          row[u] = std::min(row[u], z);
        }
      }
    }
  }
}

std::vector<VisibleVertex> FieldProjector::visible_vertices(const ViewCamera& camera, float depth_tolerance_mm) {
  if (++pass_ == 0) {  // the stamp wrapped: start afresh
    std::fill(stamp_.begin(), stamp_.end(), 0);
    pass_ = 1;
  }
  const CameraIntrinsics& k = camera.intrinsics;
  // Frustum culling: a cell whose box lies wholly outside the image (pinhole, with
  // a margin for the lens) or behind the camera is skipped.
  std::vector<std::uint32_t> cells;
  const Pass pass(camera);
  const double margin = 0.25 * std::max(k.width_px, k.height_px);
  for (std::uint32_t c = 0; c < index_.cells().size(); ++c) {
    const auto& box = index_.cells()[c].box;
    double u_lo = INFINITY, u_hi = -INFINITY, v_lo = INFINITY, v_hi = -INFINITY;
    bool straddles = false;
    int behind = 0;
    for (int corner = 0; corner < 8; ++corner) {
      const Eigen::Vector3d x =
          pass.rotation * box.corner(static_cast<Eigen::AlignedBox3f::CornerType>(corner)).cast<double>() + pass.translation;
      if (x.z() <= 1.0) {
        ++behind;
        straddles = true;
        continue;
      }
      const double u = k.fx * x.x() / x.z() + k.cx, v = k.fy * x.y() / x.z() + k.cy;
      u_lo = std::min(u_lo, u);
      u_hi = std::max(u_hi, u);
      v_lo = std::min(v_lo, v);
      v_hi = std::max(v_hi, v);
    }
    if (behind == 8) continue;
    if (!straddles && (u_hi < -margin || u_lo > k.width_px + margin || v_hi < -margin || v_lo > k.height_px + margin)) continue;
    cells.push_back(c);
  }
  render_depth(pass, cells);
  std::vector<VisibleVertex> out;
  std::size_t candidates = 0;
  for (const auto c : cells) candidates += index_.cells()[c].vertices.size();
  out.reserve(candidates);
  const Eigen::Vector3d centre = camera.cam_from_part.inverse().translation();
  const float pixel_angle = static_cast<float>(1 / (0.5 * (k.fx + k.fy)));
  for (const auto c : cells) {
    for (const auto vertex : index_.cells()[c].vertices) {
      if (!project_vertex(pass, vertex)) continue;
      const Eigen::Vector3f& p = projected_[vertex];
      if (p.x() < 0 || p.y() < 0 || p.x() > static_cast<float>(k.width_px - 1) || p.y() > static_cast<float>(k.height_px - 1)) continue;
      const Eigen::Vector3f to_camera = (centre.cast<float>() - mesh_.vertices[vertex]).normalized();
      const float cos_incidence = mesh_.normals[vertex].dot(to_camera);
      if (cos_incidence <= 0.02f) continue;  // facing away, or grazing beyond 89 deg
      // The nearest surface among the four pixel centres around the projection: an
      // occluder's edge passing between the vertex and its nearest centre still counts.
      const int u0 = static_cast<int>(std::floor(p.x())), v0 = static_cast<int>(std::floor(p.y()));
      const int u1 = std::min(u0 + 1, k.width_px - 1), v1 = std::min(v0 + 1, k.height_px - 1);
      const float nearest = std::min({depth_.at(u0, v0), depth_.at(u1, v0), depth_.at(u0, v1), depth_.at(u1, v1)});
      // A pixel spans z * pixel_angle on a surface facing the camera, divided by
      // cos(incidence) along the slope; the depth changes by that times tan.
      const float slope = std::sqrt(std::max(0.0f, 1 - cos_incidence * cos_incidence)) / cos_incidence;
      const float tolerance = depth_tolerance_mm + 1.0f * p.z() * pixel_angle * slope;
      if (p.z() > nearest + tolerance) continue;
      out.push_back({vertex, p.x(), p.y(), p.z(), cos_incidence});
    }
  }
  return out;
}

}  // namespace thermocell
