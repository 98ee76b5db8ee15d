#include "reconstruction/model/outline.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <utility>

namespace thermocell {
namespace {

using EdgeKey = std::uint64_t;  // mesh.hpp edge_key

double distance_to_segment(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double length2 = ab.squaredNorm();
  const double t = length2 > 0 ? std::clamp((p - a).dot(ab) / length2, 0.0, 1.0) : 0.0;
  return (p - (a + t * ab)).norm();
}

// Keeps the points of loop[first..last] (indices modulo its size) that the
// tolerance needs, first excluded, last included.
void douglas_peucker(const std::vector<Eigen::Vector3d>& loop, std::size_t first, std::size_t last, double tolerance,
                     std::vector<Eigen::Vector3d>& out) {
  const std::size_t n = loop.size();
  double farthest = -1;
  std::size_t at = first;
  for (std::size_t i = first + 1; i < last; ++i) {
    const double d = distance_to_segment(loop[i % n], loop[first % n], loop[last % n]);
    if (d > farthest) {
      farthest = d;
      at = i;
    }
  }
  if (farthest > tolerance) {
    douglas_peucker(loop, first, at, tolerance, out);
    douglas_peucker(loop, at, last, tolerance, out);
    return;
  }
  out.push_back(loop[last % n]);
}

}  // namespace

std::vector<Eigen::Vector3d> level_contour(const Mesh& mesh, const std::vector<std::uint32_t>& region, const std::vector<float>& signed_contrast,
                                           double level) {
  std::vector<char> in_region(mesh.vertex_count(), 0);
  for (const auto v : region) in_region[v] = 1;
  const auto value = [&](std::uint32_t v) {
    const float c = signed_contrast[v];
    return std::isfinite(c) ? static_cast<double>(c) - level : -level;
  };
  // Each triangle the contour crosses gives one segment between two of its edges;
  // a crossed edge joins the segments of its two triangles.
  std::map<EdgeKey, Eigen::Vector3d> crossing;
  std::map<EdgeKey, std::vector<EdgeKey>> joined;
  for (const auto& t : mesh.triangles) {
    if (!in_region[t[0]] && !in_region[t[1]] && !in_region[t[2]]) continue;
    std::vector<EdgeKey> crossed;
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = t[static_cast<std::size_t>(k)], b = t[static_cast<std::size_t>((k + 1) % 3)];
      const double fa = value(a), fb = value(b);
      if ((fa >= 0) == (fb >= 0)) continue;
      const EdgeKey key = edge_key(a, b);
      if (!crossing.count(key)) {
        const double s = fa / (fa - fb);
        crossing[key] = (1 - s) * mesh.vertices[a].cast<double>() + s * mesh.vertices[b].cast<double>();
      }
      crossed.push_back(key);
    }
    if (crossed.size() != 2) continue;
    joined[crossed[0]].push_back(crossed[1]);
    joined[crossed[1]].push_back(crossed[0]);
  }
  // Walk the chains; an open one (the contour leaving the region) is closed by its ends.
  std::map<EdgeKey, char> visited;
  std::vector<Eigen::Vector3d> best;
  double best_length = 0;
  const auto walk = [&](EdgeKey start) {
    std::vector<Eigen::Vector3d> chain;
    EdgeKey previous = start, at = start;
    while (true) {
      visited[at] = 1;
      chain.push_back(crossing[at]);
      const auto& next = joined[at];
      const auto step = std::find_if(next.begin(), next.end(), [&](const EdgeKey& e) { return e != previous && !visited[e]; });
      if (step == next.end()) break;
      previous = at;
      at = *step;
    }
    double length = 0;
    for (std::size_t i = 0; i < chain.size(); ++i) length += (chain[(i + 1) % chain.size()] - chain[i]).norm();
    if (chain.size() >= 3 && length > best_length) {
      best_length = length;
      best = std::move(chain);
    }
  };
  // Open chains from their ends first, so that each is walked whole.
  for (const auto& [key, next] : joined) {
    if (next.size() == 1 && !visited[key]) walk(key);
  }
  for (const auto& [key, next] : joined) {
    if (!visited[key]) walk(key);
  }
  return best;
}

std::vector<Eigen::Vector3d> simplify_closed_polyline(const std::vector<Eigen::Vector3d>& loop, double tolerance_mm) {
  if (loop.size() <= 3) return loop;
  // Split at the point farthest from the first: two open halves, each simplified.
  std::size_t far = 0;
  for (std::size_t i = 1; i < loop.size(); ++i) {
    if ((loop[i] - loop[0]).squaredNorm() > (loop[far] - loop[0]).squaredNorm()) far = i;
  }
  std::vector<Eigen::Vector3d> out{loop[0]};
  douglas_peucker(loop, 0, far, tolerance_mm, out);
  douglas_peucker(loop, far, loop.size(), tolerance_mm, out);
  out.pop_back();  // loop[size % size] is loop[0] again
  return out;
}

}  // namespace thermocell
