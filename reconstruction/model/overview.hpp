#pragma once

#include <opencv2/core.hpp>

#include <vector>

#include "reconstruction/mesh/mesh.hpp"
#include "reconstruction/mesh/mesh_io.hpp"
#include "reconstruction/model/texture.hpp"

// A flat picture of a coloured layer for print (report.pdf): the part seen
// orthographically along its thinnest extent, from the side its normals face,
// with each defect circled and numbered and a 100 mm scale bar. A panel or a
// shallow shell shows whole; a deep part (a tube) shows only its outer side.
namespace thermocell {

// The view is worked out once per mesh (its principal axes, the triangles' depth
// order); render() then draws each layer's colours through it.
class Overview {
 public:
  // `width_px` wide, as tall as the part's proportions ask (at most width_px).
  Overview(const Mesh& mesh, int width_px);
  // `colors`: one per vertex (grey where unseen). BGR.
  cv::Mat render(const std::vector<Rgb>& colors, const std::vector<Defect>& defects) const;

 private:
  cv::Point pixel(const Eigen::Vector3d& in_view) const;

  const Mesh& mesh_;
  int width_px_;
  int height_px_ = 0;
  double scale_ = 1;  // px per mm
  Eigen::Vector3d mean_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d across_, up_, view_;
  Eigen::Vector2d lo_, hi_;
  std::vector<cv::Point> corners_;    // per vertex, in the picture
  std::vector<std::size_t> order_;    // triangles, far to near
};

}  // namespace thermocell
