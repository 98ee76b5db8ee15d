#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <vector>

// CAD data laid over the 3D model: edges, stringer lines, weld or fastener
// points, in part coordinates, from a file the plan names (`overlays`), exported
// as lines and points into model.glb.
//
// JSON (thermocell-overlay-v1):
//   {"format": "thermocell-overlay-v1", "name": "frames",
//    "polylines": [{"name": "frame 12", "points": [[x, y, z], ...]}, ...],
//    "points": [{"name": "weld 1", "at": [x, y, z]}, ...]}
// CSV, one row a point: `kind,name,x,y,z` with kind `line` or `point`; the rows of
// one line name, one after the other, are its polyline. A first row starting with
// `kind` is a header; `#` starts a comment row.
namespace thermocell {

struct OverlayPolyline {
  std::string name;
  std::vector<Eigen::Vector3d> points;  // at least two, in order
};

struct OverlayPoint {
  std::string name;
  Eigen::Vector3d at = Eigen::Vector3d::Zero();
};

struct Overlay {
  std::filesystem::path file;
  std::string name;  // the JSON's name, else the file's stem
  std::vector<OverlayPolyline> polylines;
  std::vector<OverlayPoint> points;
};

// A .json or .csv overlay file. Throws std::runtime_error naming the file and the
// element (JSON) or line (CSV) that is wrong: not a number, not finite, a line of
// one point, a name that is not UTF-8, an unknown kind, or nothing in the file.
Overlay load_overlay(const std::filesystem::path& file);

}  // namespace thermocell
