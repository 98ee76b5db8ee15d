#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "reconstruction/camera/camera.hpp"
#include "reconstruction/mesh/mesh.hpp"
#include "reconstruction/geometry/rigid.hpp"

// Which vertices of the part a camera sees, and where: frustum culling over a
// spatial index built once per mesh, a z-buffer of the triangles projected with
// the full lens model, and a depth test per vertex. The same rasteriser renders
// the part for the thermal scene simulator.
namespace thermocell {

class MeshIndex {
 public:
  struct Cell {
    Eigen::AlignedBox3f box;
    std::vector<std::uint32_t> triangles;  // whose centroid lies in the cell
    std::vector<std::uint32_t> vertices;   // that lie in the cell
  };
  // `cell_mm` 0: about 32 x 32 vertices' worth of surface per cell.
  explicit MeshIndex(const Mesh& mesh, float cell_mm = 0);
  const std::vector<Cell>& cells() const { return cells_; }

 private:
  std::vector<Cell> cells_;
};

struct ViewCamera {
  CameraIntrinsics intrinsics;
  Rigid3d cam_from_part;
};

struct VisibleVertex {
  std::uint32_t vertex = 0;
  float u = 0;  // pixel, OpenCV convention
  float v = 0;
  float depth_mm = 0;       // z in the camera frame
  float cos_incidence = 0;  // between the vertex normal and the line of sight
};

struct DepthBuffer {
  int width = 0;
  int height = 0;
  std::vector<float> depth;  // z in the camera frame, +inf where no triangle
  float at(int u, int v) const { return depth[static_cast<std::size_t>(v) * width + u]; }
};

// Keeps buffers between fields: one projector per thread.
class FieldProjector {
 public:
  explicit FieldProjector(const Mesh& mesh, const MeshIndex& index);

  // The vertices the camera sees: in the image, facing the camera, and not behind
  // another part of the mesh (depth within `depth_tolerance_mm` plus the depth a
  // pixel spans at the vertex's incidence).
  std::vector<VisibleVertex> visible_vertices(const ViewCamera& camera, float depth_tolerance_mm = 0.5f);
  const DepthBuffer& depth_buffer() const { return depth_; }

 private:
  // One camera's transform as a matrix, and its lens' fold-back limit.
  struct Pass {
    explicit Pass(const ViewCamera& camera);
    const CameraIntrinsics& intrinsics;
    Eigen::Matrix3d rotation;
    Eigen::Vector3d translation;
    double fold_limit;  // on the normalised radius
  };
  void render_depth(const Pass& pass, const std::vector<std::uint32_t>& cells);
  bool project_vertex(const Pass& pass, std::uint32_t vertex);

  const Mesh& mesh_;
  const MeshIndex& index_;
  DepthBuffer depth_;
  // Per vertex, valid where stamp_ equals the current pass: its projection.
  std::vector<std::uint32_t> stamp_;
  std::vector<Eigen::Vector3f> projected_;  // u, v, z (z <= 0: behind the camera or outside the lens model)
  std::uint32_t pass_ = 0;
};

}  // namespace thermocell
