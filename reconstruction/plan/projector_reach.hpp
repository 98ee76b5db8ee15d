#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "reconstruction/mesh/mesh.hpp"
#include "reconstruction/camera/projection.hpp"

// Which of a cell's laser projectors can draw a point of the part. A projector reaches a point when the point lies in its
// field of view and range, its beam meets the part there first (nothing of the
// part stands in the way) and meets it from the outside at no less than the
// projector's minimum incidence: a grazing beam smears the mark into an ellipse
// whose centre the spot detector cannot find to the thesis' 0.3 mm.
namespace thermocell {

// A projector as the cell calibrates it, in part coordinates. The field of view is
// a circular cone about the optical axis: the inscribed circle of a galvo scanner's
// square field, so that what it accepts the scanner reaches in any roll.
struct ProjectorSite {
  std::string name;
  Eigen::Vector3d position_mm = Eigen::Vector3d::Zero();  // the beam's origin (the galvo mirrors)
  Eigen::Vector3d axis = -Eigen::Vector3d::UnitZ();       // unit, the optical axis towards the part
  double field_of_view_deg = 60;                          // full cone angle
  double min_range_mm = 0;
  double max_range_mm = 1e9;
  // Between the beam and the surface's tangent plane: 90 is square on.
  double min_incidence_deg = 0;
};

enum class ReachVerdict { Reaches, OutOfRange, OutsideFieldOfView, OffSurface, Occluded, BackFacing, TooGrazing };
std::string_view to_string(ReachVerdict verdict);

struct Reach {
  ReachVerdict verdict = ReachVerdict::Reaches;
  double range_mm = 0;
  double off_axis_deg = 0;
  double incidence_deg = 0;  // where the beam meets the part at the point; 0 when it does not
  bool reaches() const { return verdict == ReachVerdict::Reaches; }
  // "out of range (3412 mm, range 500-3000 mm)", for refusals.
  std::string describe(const ProjectorSite& site) const;
};

// The part as the beams see it: the mesh and its spatial index, built once.
class ReachModel {
 public:
  // A point counts as on the surface when the beam meets the part within this
  // distance of it (a plan's points are written to 1 um; a hand-made one may be off).
  static constexpr double kSurfaceToleranceMm = 1.0;

  explicit ReachModel(const Mesh& mesh);
  Reach reach(const ProjectorSite& site, const Eigen::Vector3d& point) const;

 private:
  struct Hit {
    double distance_mm;
    Eigen::Vector3d normal;  // interpolated vertex normal, outward
  };
  // Every crossing of the segment from `origin` to `until_mm` along `direction`, nearest first.
  std::vector<Hit> cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction, double until_mm) const;

  // The vertex within kSurfaceToleranceMm of `point`, nearest first.
  std::optional<std::uint32_t> nearest_vertex(const Eigen::Vector3d& point) const;

  const Mesh& mesh_;
  MeshIndex index_;
};

// Which projector draws each point: the one site that reaches all of them if there
// is one (a field's points then share one alignment error, which PnP absorbs into
// the pose best), otherwise per point the site that meets it most squarely. Ties go
// to the earlier site. `unreached` is the first point no site reaches, with each
// site's reason.
struct ProjectorAssignment {
  std::vector<std::size_t> site_of_point;
  struct Unreached {
    std::size_t point = 0;
    std::vector<Reach> per_site;
  };
  std::optional<Unreached> unreached;
};
ProjectorAssignment assign_projectors(const ReachModel& model, const std::vector<ProjectorSite>& sites,
                                      const std::vector<Eigen::Vector3d>& points);

// The one site that reaches every point of a figure (a defect's outline drawn by
// two projectors would show their two alignment errors as a step in the line): the
// assignment's whole-set site; none, and why, when no one site does.
struct FigureReach {
  std::optional<std::size_t> site;
  std::string problem;
};
FigureReach figure_reach(const ReachModel& model, const std::vector<ProjectorSite>& sites,
                         const std::vector<Eigen::Vector3d>& points);

// "no projector reaches it: left: occluded by the part; right: outside the field of view (41.2 deg off axis, 30 half angle)".
std::string describe_unreached(const std::vector<ProjectorSite>& sites, const std::vector<Reach>& per_site);

}  // namespace thermocell
