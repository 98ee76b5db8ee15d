#include "reconstruction/plan/projector_reach.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "core/enum_names.hpp"

namespace thermocell {
namespace {

constexpr double kDegPerRad = 180 / std::numbers::pi;

// Slab test of the segment [0, until] along `direction` against a cell's box.
bool crosses_box(const Eigen::AlignedBox3f& box, const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                 double until_mm) {
  if (box.isEmpty()) return false;
  double near = 0, far = until_mm;
  for (int i = 0; i < 3; ++i) {
    const double lo = box.min()[i] - 1e-3, hi = box.max()[i] + 1e-3;
    if (std::abs(direction[i]) < 1e-12) {
      if (origin[i] < lo || origin[i] > hi) return false;
      continue;
    }
    double a = (lo - origin[i]) / direction[i], b = (hi - origin[i]) / direction[i];
    if (a > b) std::swap(a, b);
    near = std::max(near, a);
    far = std::min(far, b);
    if (near > far) return false;
  }
  return true;
}

}  // namespace

constexpr std::string_view kReachVerdictNames[] = {"reaches",
                                                   "out of range",
                                                   "outside the field of view",
                                                   "not on the part's surface along the beam",
                                                   "occluded by the part",
                                                   "on the side of the part facing away",
                                                   "too grazing"};

std::string_view to_string(ReachVerdict verdict) {
  return name_at(kReachVerdictNames, verdict, "?");
}

std::string Reach::describe(const ProjectorSite& site) const {
  switch (verdict) {
    case ReachVerdict::OutOfRange:
      return fmt::format("out of range ({:.0f} mm, range {:.0f}-{:.0f} mm)", range_mm, site.min_range_mm, site.max_range_mm);
    case ReachVerdict::OutsideFieldOfView:
      return fmt::format("outside the field of view ({:.1f} deg off axis, half angle {:.1f})", off_axis_deg,
                         site.field_of_view_deg / 2);
    case ReachVerdict::TooGrazing:
      return fmt::format("too grazing ({:.1f} deg to the surface, at least {:.1f})", incidence_deg, site.min_incidence_deg);
    default: return std::string(to_string(verdict));
  }
}

ReachModel::ReachModel(const Mesh& mesh) : mesh_(mesh), index_(mesh) {}

std::vector<ReachModel::Hit> ReachModel::cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                                              double until_mm) const {
  std::vector<Hit> hits;
  for (const MeshIndex::Cell& cell : index_.cells()) {
    if (!crosses_box(cell.box, origin, direction, until_mm)) continue;
    for (const std::uint32_t t : cell.triangles) {
      // Moeller-Trumbore, in double: at 3 m a float's 0.2 um is fine, its products are not.
      const auto& tri = mesh_.triangles[t];
      const Eigen::Vector3d a = mesh_.vertices[tri[0]].cast<double>(), b = mesh_.vertices[tri[1]].cast<double>(),
                            c = mesh_.vertices[tri[2]].cast<double>();
      const Eigen::Vector3d e1 = b - a, e2 = c - a, p = direction.cross(e2);
      const double det = e1.dot(p);
      if (std::abs(det) < 1e-12) continue;
      const Eigen::Vector3d s = origin - a;
      const double u = s.dot(p) / det;
      if (u < -1e-9 || u > 1 + 1e-9) continue;
      const Eigen::Vector3d q = s.cross(e1);
      const double v = direction.dot(q) / det;
      if (v < -1e-9 || u + v > 1 + 1e-9) continue;
      const double distance = e2.dot(q) / det;
      if (distance < 0 || distance > until_mm) continue;
      Eigen::Vector3d normal = (1 - u - v) * mesh_.normals[tri[0]].cast<double>() + u * mesh_.normals[tri[1]].cast<double>() +
                               v * mesh_.normals[tri[2]].cast<double>();
      if (normal.norm() < 1e-9) normal = e1.cross(e2);
      hits.push_back({distance, normal.normalized()});
    }
  }
  std::sort(hits.begin(), hits.end(), [](const Hit& x, const Hit& y) { return x.distance_mm < y.distance_mm; });
  return hits;
}

std::optional<std::uint32_t> ReachModel::nearest_vertex(const Eigen::Vector3d& point) const {
  std::optional<std::uint32_t> best;
  double best_mm = kSurfaceToleranceMm;
  const Eigen::Vector3f p = point.cast<float>();
  for (const MeshIndex::Cell& cell : index_.cells()) {
    if (cell.box.exteriorDistance(p) > kSurfaceToleranceMm) continue;
    for (const std::uint32_t v : cell.vertices) {
      const double d = (mesh_.vertices[v].cast<double>() - point).norm();
      if (d <= best_mm) {
        best = v;
        best_mm = d;
      }
    }
  }
  return best;
}

Reach ReachModel::reach(const ProjectorSite& site, const Eigen::Vector3d& point) const {
  Reach r;
  const Eigen::Vector3d to_point = point - site.position_mm;
  r.range_mm = to_point.norm();
  const Eigen::Vector3d direction = to_point / std::max(r.range_mm, 1e-9);
  r.off_axis_deg = std::acos(std::clamp(direction.dot(site.axis.normalized()), -1.0, 1.0)) * kDegPerRad;
  if (r.range_mm < site.min_range_mm || r.range_mm > site.max_range_mm) {
    r.verdict = ReachVerdict::OutOfRange;
    return r;
  }
  if (r.off_axis_deg > site.field_of_view_deg / 2) {
    r.verdict = ReachVerdict::OutsideFieldOfView;
    return r;
  }
  const std::vector<Hit> hits = cast(site.position_mm, direction, r.range_mm + kSurfaceToleranceMm);
  const auto at_point = std::find_if(hits.begin(), hits.end(), [&](const Hit& h) {
    return std::abs(h.distance_mm - r.range_mm) <= kSurfaceToleranceMm;
  });
  Eigen::Vector3d normal;
  if (at_point != hits.end()) {
    normal = at_point->normal;
  } else if (const auto vertex = nearest_vertex(point)) {
    // On the part's rim (a plan's point on the edge of a cut-out, written to 1 um):
    // the beam passes a hair outside the last triangle. The vertex stands for it.
    normal = mesh_.normals[*vertex].cast<double>();
  } else {
    r.verdict = ReachVerdict::OffSurface;
    return r;
  }
  const double cos_to_normal = -direction.dot(normal);
  r.incidence_deg = std::asin(std::clamp(std::abs(cos_to_normal), 0.0, 1.0)) * kDegPerRad;
  const bool blocked = !hits.empty() && hits.front().distance_mm < r.range_mm - kSurfaceToleranceMm;
  if (blocked) {
    r.verdict = ReachVerdict::Occluded;
  } else if (cos_to_normal <= 0) {
    r.verdict = ReachVerdict::BackFacing;
  } else if (r.incidence_deg < site.min_incidence_deg) {
    r.verdict = ReachVerdict::TooGrazing;
  }
  return r;
}

ProjectorAssignment assign_projectors(const ReachModel& model, const std::vector<ProjectorSite>& sites,
                                      const std::vector<Eigen::Vector3d>& points) {
  ProjectorAssignment out;
  std::vector<std::vector<Reach>> reach(points.size());
  for (std::size_t p = 0; p < points.size(); ++p) {
    for (const ProjectorSite& site : sites) reach[p].push_back(model.reach(site, points[p]));
  }
  // One site for the whole set: the one whose worst incidence is best.
  std::optional<std::size_t> whole;
  double whole_worst = -1;
  for (std::size_t s = 0; s < sites.size(); ++s) {
    double worst = std::numeric_limits<double>::infinity();
    bool all = true;
    for (const auto& per_point : reach) {
      all = all && per_point[s].reaches();
      worst = std::min(worst, per_point[s].incidence_deg);
    }
    if (all && worst > whole_worst) {
      whole = s;
      whole_worst = worst;
    }
  }
  if (whole) {
    out.site_of_point.assign(points.size(), *whole);
    return out;
  }
  for (std::size_t p = 0; p < points.size(); ++p) {
    std::optional<std::size_t> best;
    for (std::size_t s = 0; s < sites.size(); ++s) {
      if (reach[p][s].reaches() && (!best || reach[p][s].incidence_deg > reach[p][*best].incidence_deg)) best = s;
    }
    if (!best) {
      out.site_of_point.clear();
      out.unreached = ProjectorAssignment::Unreached{p, reach[p]};
      return out;
    }
    out.site_of_point.push_back(*best);
  }
  return out;
}

FigureReach figure_reach(const ReachModel& model, const std::vector<ProjectorSite>& sites,
                         const std::vector<Eigen::Vector3d>& points) {
  const ProjectorAssignment a = assign_projectors(model, sites, points);
  if (a.unreached) {
    const Eigen::Vector3d& p = points[a.unreached->point];
    return {std::nullopt, fmt::format("point ({:.1f}, {:.1f}, {:.1f}): {}", p.x(), p.y(), p.z(),
                                      describe_unreached(sites, a.unreached->per_site))};
  }
  if (!a.site_of_point.empty() && std::any_of(a.site_of_point.begin(), a.site_of_point.end(),
                                              [&](std::size_t s) { return s != a.site_of_point.front(); })) {
    return {std::nullopt, "no one projector reaches the whole figure; each part of it is reached by another"};
  }
  return {a.site_of_point.empty() ? std::optional<std::size_t>() : a.site_of_point.front(), ""};
}

std::string describe_unreached(const std::vector<ProjectorSite>& sites, const std::vector<Reach>& per_site) {
  std::string out = sites.size() == 1 ? "the projector does not reach it: " : "no projector reaches it: ";
  for (std::size_t s = 0; s < sites.size(); ++s) {
    out += (s == 0 ? "" : "; ") + sites[s].name + ": " + per_site[s].describe(sites[s]);
  }
  return out;
}

}  // namespace thermocell
