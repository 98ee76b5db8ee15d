#pragma once

#include <opencv2/core.hpp>

#include <vector>

#include "reconstruction/mesh.hpp"
#include "reconstruction/mesh_io.hpp"
#include "reconstruction/texture.hpp"

// A flat picture of a coloured layer for print (report.pdf): the part seen
// orthographically along its thinnest extent, from the side its normals face,
// with each defect circled and numbered and a 100 mm scale bar. A panel or a
// shallow shell shows whole; a deep part (a tube) shows only its outer side.
namespace thermocell {

// `colors`: one per vertex (grey where unseen). BGR, `width_px` wide, as tall as the
// part's proportions ask (at most width_px).
cv::Mat render_overview(const Mesh& mesh, const std::vector<Rgb>& colors, const std::vector<Defect>& defects, int width_px);

}  // namespace thermocell
