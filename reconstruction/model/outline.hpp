#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "reconstruction/mesh/mesh.hpp"

// A found defect's outline on the mesh, for the laser projector to draw on the part
// (thermocellctl project) and the report.
namespace thermocell {

// The closed contour, on the triangles with a corner in `region` (a defect's
// vertices), where `signed_contrast` (per vertex, positive inside the defect; NaN
// where unmeasured, taken as outside) crosses `level`: each crossing interpolated
// linearly along its edge. Of the loops found, the longest; a contour that leaves
// the triangles is closed by its ends. Empty when there is none.
std::vector<Eigen::Vector3d> level_contour(const Mesh& mesh, const std::vector<std::uint32_t>& region, const std::vector<float>& signed_contrast,
                                           double level);

// Douglas-Peucker on a closed polyline: every dropped point within `tolerance_mm` of
// the kept polyline. The first point is not repeated at the end, in and out.
std::vector<Eigen::Vector3d> simplify_closed_polyline(const std::vector<Eigen::Vector3d>& loop, double tolerance_mm);

}  // namespace thermocell
