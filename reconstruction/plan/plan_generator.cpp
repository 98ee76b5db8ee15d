#include "reconstruction/plan/plan_generator.hpp"

#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "reconstruction/geometry/geometry.hpp"
#include "reconstruction/camera/projection.hpp"

namespace thermocell {
namespace {

// A grid refined this many times past its first estimate without covering the part
// means the request cannot cover it (a surface far from its plane, or a stand-off
// too close for the part's curvature).
constexpr int kMaxRefinements = 12;
// Reference point candidates lie in the central part of their image cell, so that
// the points of neighbouring cells stay at least (1 - kCellCore) of a cell apart.
constexpr double kCellCore = 0.6;
// Candidates tried per cell and per pass of the placement: the mesh may have
// thousands of vertices in a cell; their out-of-plane distance varies smoothly.
constexpr std::size_t kCandidatesPerCell = 150;
constexpr int kPlacementPasses = 3;
// A point moves only for at least this much more depth spread (mm): sub-micrometre
// gains would scatter the points over their cells for nothing.
constexpr double kMinSpreadGainMm = 1e-3;

// The part's best-fit plane (area-weighted), its normal e3 on the side the vertex
// normals face; e1 along the longer side of the smallest rectangle around the part
// in that plane, which needs the fewest fields. Among rectangles within
// kRectangleTolerance of the smallest, the one nearest the part's x axis: a square
// or round part is then planned along its drawing's axes.
struct PartFrame {
  Eigen::Vector3d centroid;
  Eigen::Vector3d e1, e2, e3;
};

constexpr double kRectangleTolerance = 0.005;

PartFrame part_frame(const Mesh& mesh, const std::vector<float>& areas) {
  double total = 0;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal_sum = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    total += areas[i];
    centroid += areas[i] * mesh.vertices[i].cast<double>();
    normal_sum += areas[i] * mesh.normals[i].cast<double>();
  }
  if (total <= 0) throw std::runtime_error("the mesh has no surface area (no triangles)");
  centroid /= total;
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Eigen::Vector3d d = mesh.vertices[i].cast<double>() - centroid;
    scatter += areas[i] * d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(scatter);  // ascending eigenvalues
  PartFrame frame;
  frame.centroid = centroid;
  frame.e3 = eigen.eigenvectors().col(0);
  if (frame.e3.dot(normal_sum) < 0) frame.e3 = -frame.e3;

  // In-plane reference: the part's x axis, or its y axis for a part standing in y-z.
  Eigen::Vector3d x_ref = Eigen::Vector3d::UnitX() - frame.e3.x() * frame.e3;
  if (x_ref.norm() < 0.1) x_ref = Eigen::Vector3d::UnitY() - frame.e3.y() * frame.e3;
  x_ref.normalize();
  const Eigen::Vector3d y_ref = frame.e3.cross(x_ref);
  std::vector<Eigen::Vector2d> flat(mesh.vertices.size());
  std::vector<cv::Point2f> flat_f(mesh.vertices.size());
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Eigen::Vector3d d = mesh.vertices[i].cast<double>() - centroid;
    flat[i] = {d.dot(x_ref), d.dot(y_ref)};
    flat_f[i] = {static_cast<float>(flat[i].x()), static_cast<float>(flat[i].y())};
  }
  // Every rectangle's extents are those of the outline's convex hull: a few hundred
  // points to turn through 180 angles instead of every vertex.
  std::vector<int> hull_indices;
  cv::convexHull(flat_f, hull_indices, false, false);
  std::vector<Eigen::Vector2d> hull;
  for (const int i : hull_indices) hull.push_back(flat[static_cast<std::size_t>(i)]);
  struct Rectangle {
    double angle_deg, area, extent_u, extent_v;
  };
  std::vector<Rectangle> rectangles;
  for (int step = 0; step < 180; ++step) {  // 1 deg: a 1 m part's rectangle grows < 9 mm off the best angle
    const double angle = step * std::numbers::pi / 180;
    const Eigen::Vector2d u(std::cos(angle), std::sin(angle)), v(-std::sin(angle), std::cos(angle));
    double u_min = std::numeric_limits<double>::infinity(), u_max = -u_min, v_min = u_min, v_max = -u_min;
    for (const auto& p : hull) {
      u_min = std::min(u_min, p.dot(u));
      u_max = std::max(u_max, p.dot(u));
      v_min = std::min(v_min, p.dot(v));
      v_max = std::max(v_max, p.dot(v));
    }
    rectangles.push_back({static_cast<double>(step), (u_max - u_min) * (v_max - v_min), u_max - u_min, v_max - v_min});
  }
  double smallest = std::numeric_limits<double>::infinity();
  for (const auto& r : rectangles) smallest = std::min(smallest, r.area);
  const Rectangle* chosen = nullptr;
  for (const auto& r : rectangles) {
    const double off_axis = std::min(r.angle_deg, 180 - r.angle_deg);
    if (r.area <= smallest * (1 + kRectangleTolerance) &&
        (chosen == nullptr || off_axis < std::min(chosen->angle_deg, 180 - chosen->angle_deg))) {
      chosen = &r;
    }
  }
  double angle = chosen->angle_deg * std::numbers::pi / 180;
  if (chosen->extent_v > chosen->extent_u) angle += std::numbers::pi / 2;
  frame.e1 = std::cos(angle) * x_ref + std::sin(angle) * y_ref;
  // A deterministic sign: the long axis points along its largest positive component.
  Eigen::Index largest = 0;
  frame.e1.cwiseAbs().maxCoeff(&largest);
  if (frame.e1(largest) < 0) frame.e1 = -frame.e1;
  frame.e2 = frame.e3.cross(frame.e1);
  return frame;
}

// The coordinates the field grid is laid in: (a, b) along the surface, a along the
// longer side, and h off it towards the side the normals face. A plane (the
// part's best-fit plane), or a cylinder unrolled along its arc, so that a
// fuselage shell, which turns through 180 deg, is planned in arc length.
class SurfaceMap {
 public:
  static SurfaceMap plane(const PartFrame& frame) {
    SurfaceMap map;
    map.cylinder_ = false;
    map.origin_ = frame.centroid;
    map.u_ = frame.e1;
    map.v_ = frame.e2;
    map.n_ = frame.e3;
    return map;
  }
  // `axis_point` on the axis, `reference` the radial direction of arc 0, `side` +1
  // when the normals point away from the axis (the outer skin), -1 towards it.
  static SurfaceMap cylinder(const Eigen::Vector3d& axis_point, const Eigen::Vector3d& axis,
                             const Eigen::Vector3d& reference, double radius, double side) {
    SurfaceMap map;
    map.cylinder_ = true;
    map.origin_ = axis_point;
    map.u_ = reference;
    map.v_ = axis.cross(reference);
    map.n_ = axis;
    map.radius_ = radius;
    map.side_ = side;
    return map;
  }

  bool is_cylinder() const { return cylinder_; }
  void swap_sides() { swapped_ = !swapped_; }

  Eigen::Vector3d coordinates(const Eigen::Vector3d& p) const {
    const Eigen::Vector3d q = p - origin_;
    Eigen::Vector3d c;
    if (!cylinder_) {
      c = {q.dot(u_), q.dot(v_), q.dot(n_)};
    } else {
      const double axial = q.dot(n_);
      const Eigen::Vector3d radial = q - axial * n_;
      const double angle = std::atan2(radial.dot(v_), radial.dot(u_));
      c = {radius_ * angle, axial, side_ * (radial.norm() - radius_)};
    }
    if (swapped_) std::swap(c.x(), c.y());
    return c;
  }

  Eigen::Vector3d point(double a, double b, double h) const {
    if (swapped_) std::swap(a, b);
    if (!cylinder_) return origin_ + a * u_ + b * v_ + h * n_;
    const double angle = a / radius_;
    return origin_ + b * n_ + (radius_ + side_ * h) * (std::cos(angle) * u_ + std::sin(angle) * v_);
  }

  // The direction of growing a at (a, b): where the image width goes.
  Eigen::Vector3d along_a(double a) const {
    if (!cylinder_) return swapped_ ? v_ : u_;
    if (swapped_) return n_;
    const double angle = a / radius_;
    return -std::sin(angle) * u_ + std::cos(angle) * v_;
  }

  // The direction the surface faces at `p` if it were the map's ideal surface.
  Eigen::Vector3d ideal_normal(const Eigen::Vector3d& p) const {
    if (!cylinder_) return n_;
    const Eigen::Vector3d q = p - origin_;
    return side_ * (q - q.dot(n_) * n_).normalized();
  }

 private:
  bool cylinder_ = false;
  bool swapped_ = false;
  Eigen::Vector3d origin_, u_, v_, n_;  // cylinder: n_ is the axis, u_ and v_ span the cross-section
  double radius_ = 0;
  double side_ = 1;
};

// Largest angle between a vertex normal and the map's ideal normal, and where.
std::pair<double, std::size_t> worst_tilt_deg(const Mesh& mesh, const std::vector<float>& areas, const SurfaceMap& map) {
  double worst = 1;
  std::size_t where = 0;
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    if (areas[i] <= 0) continue;
    const double c = mesh.normals[i].cast<double>().dot(map.ideal_normal(mesh.vertices[i].cast<double>()));
    if (c < worst) {
      worst = c;
      where = i;
    }
  }
  return {std::acos(std::clamp(worst, -1.0, 1.0)) * 180 / std::numbers::pi, where};
}

// A cylinder through the part, when it is a shell: its normals are all nearly
// square to one axis (the smallest eigenvector of their scatter), and its
// cross-section fits a circle (Kasa's algebraic fit) to 2 % of the radius.
std::optional<SurfaceMap> fit_cylinder(const Mesh& mesh, const std::vector<float>& areas) {
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Eigen::Vector3d n = mesh.normals[i].cast<double>();
    scatter += areas[i] * n * n.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(scatter);
  if (eigen.eigenvalues()(0) > 0.02 * eigen.eigenvalues()(2)) return std::nullopt;
  const Eigen::Vector3d axis = eigen.eigenvectors().col(0);
  const Eigen::Vector3d p1 = eigen.eigenvectors().col(1), p2 = eigen.eigenvectors().col(2);
  Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Eigen::Vector3d p = mesh.vertices[i].cast<double>();
    const Eigen::Vector3d row(p.dot(p1), p.dot(p2), 1);
    normal += areas[i] * row * row.transpose();
    rhs -= areas[i] * (row.x() * row.x() + row.y() * row.y()) * row;
  }
  const Eigen::Vector3d k = normal.ldlt().solve(rhs);  // x^2 + y^2 + D x + E y + F = 0
  const Eigen::Vector2d centre(-k(0) / 2, -k(1) / 2);
  const double radius = std::sqrt(std::max(0.0, centre.squaredNorm() - k(2)));
  if (!std::isfinite(radius) || radius <= 0) return std::nullopt;
  const Eigen::Vector3d axis_point = centre.x() * p1 + centre.y() * p2;
  double residual = 0, total = 0, side = 0;
  Eigen::Vector3d mean_radial = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Eigen::Vector3d q = mesh.vertices[i].cast<double>() - axis_point;
    const Eigen::Vector3d radial = q - q.dot(axis) * axis;
    residual += areas[i] * std::pow(radial.norm() - radius, 2);
    total += areas[i];
    side += areas[i] * mesh.normals[i].cast<double>().dot(radial.normalized());
    mean_radial += areas[i] * radial.normalized();
  }
  if (std::sqrt(residual / total) > 0.02 * radius) return std::nullopt;
  // Arc 0 in the middle of the shell; a closed barrel has no middle.
  if (mean_radial.norm() < 0.05 * total) return std::nullopt;
  return SurfaceMap::cylinder(axis_point, axis, mean_radial.normalized(), radius, side >= 0 ? 1 : -1);
}

// The plane when the part is a height field over it; else the cylinder when it
// is a shell that is one over its cylinder.
SurfaceMap surface_map(const Mesh& mesh, const std::vector<float>& areas) {
  const SurfaceMap plane = SurfaceMap::plane(part_frame(mesh, areas));
  const auto [plane_tilt, plane_vertex] = worst_tilt_deg(mesh, areas, plane);
  if (plane_tilt <= kMaxNormalTiltDeg) return plane;
  if (const auto cylinder = fit_cylinder(mesh, areas)) {
    if (worst_tilt_deg(mesh, areas, *cylinder).first <= kMaxNormalTiltDeg) return *cylinder;
  }
  const Eigen::Vector3f& p = mesh.vertices[plane_vertex];
  throw std::runtime_error(fmt::format(
      "the surface turns {:.0f} deg away from its mean plane (at vertex {}, [{:.1f}, {:.1f}, {:.1f}] mm) and is no "
      "open cylinder shell; fields are planned over a surface within {:.0f} deg of a plane or a cylinder: split the "
      "part",
      plane_tilt, plane_vertex, p.x(), p.y(), p.z(), kMaxNormalTiltDeg));
}

void check_request(const PlanRequest& r) {
  const auto& c = r.camera;
  if (c.width_px <= 0 || c.height_px <= 0 || c.fx <= 0 || c.fy <= 0) {
    throw std::runtime_error("the camera needs a positive image size and focal lengths");
  }
  if (!(r.standoff_mm > 0)) throw std::runtime_error(fmt::format("stand-off must be positive, got {} mm", r.standoff_mm));
  if (!(r.overlap >= 0 && r.overlap <= 0.5)) {
    throw std::runtime_error(fmt::format("overlap must lie in [0, 0.5] of the image, got {}", r.overlap));
  }
  if (r.point_columns < 2 || r.point_rows < 2 || r.point_columns * r.point_rows > 100) {
    throw std::runtime_error(fmt::format("reference points need a grid of at least 2 x 2 and at most 100 cells, got {} x {}",
                                         r.point_columns, r.point_rows));
  }
  if (!(r.point_margin >= 0 && r.point_margin < 0.4)) {
    throw std::runtime_error(fmt::format("reference point margin must lie in [0, 0.4) of the image, got {}", r.point_margin));
  }
}

struct Grid {
  int columns = 0;
  int rows = 0;
};

// One evaluation of a grid: its fields (without reference points yet) with what
// each camera sees, and how much of the part the inner footprints leave uncovered.
struct GridLayout {
  Grid grid;
  std::vector<PlannedField> fields;
  std::vector<std::vector<VisibleVertex>> visible;  // per field
  double covered_area = 0;
  double inner_covered_area = 0;
};

class GridPlanner {
 public:
  GridPlanner(const Mesh& mesh, const PlanRequest& request)
      : mesh_(mesh), request_(request), areas_(vertex_areas(mesh)), map_(surface_map(mesh, areas_)), index_(mesh),
        projector_(mesh, index_) {
    for (float a : areas_) total_area_ += a;
    compute_coordinates();
    if (!(std::min(a_max_ - a_min_, b_max_ - b_min_) > 1e-3)) {
      throw std::runtime_error("the mesh has no extent along its surface (all vertices on a line)");
    }
    if (b_max_ - b_min_ > a_max_ - a_min_) {  // the image width goes along the longer side
      map_.swap_sides();
      compute_coordinates();
    }
  }

  bool cylinder() const { return map_.is_cylinder(); }

  double footprint_width_mm() const { return request_.standoff_mm * request_.camera.width_px / request_.camera.fx; }
  double footprint_height_mm() const { return request_.standoff_mm * request_.camera.height_px / request_.camera.fy; }
  double total_area() const { return total_area_; }

  Grid first_grid() const {
    const double inner_w = footprint_width_mm() * (1 - request_.overlap);
    const double inner_h = footprint_height_mm() * (1 - request_.overlap);
    return {std::max(1, static_cast<int>(std::ceil((a_max_ - a_min_) / inner_w))),
            std::max(1, static_cast<int>(std::ceil((b_max_ - b_min_) / inner_h)))};
  }

  GridLayout layout(Grid grid) {
    GridLayout out;
    out.grid = grid;
    place_fields(out);
    measure_coverage(out);
    return out;
  }

 private:
  // Each grid cell's camera aims at the middle of the surface in the cell (the
  // cell's centre, where the surface fills the cell; on a part whose outline is not
  // a rectangle, the middle of the piece the cell holds): the height of the vertex
  // nearest that point, the mean normal of the surface around it.
  void place_fields(GridLayout& out) const {
    const Grid g = out.grid;
    const double du = (a_max_ - a_min_) / g.columns;
    const double dv = (b_max_ - b_min_) / g.rows;
    const double radius = 0.25 * std::min(du, dv);
    const std::size_t cells = static_cast<std::size_t>(g.columns) * g.rows;
    const auto cell_of = [&](std::size_t i) {
      const int col = std::clamp(static_cast<int>((a_[i] - a_min_) / du), 0, g.columns - 1);
      const int row = std::clamp(static_cast<int>((b_[i] - b_min_) / dv), 0, g.rows - 1);
      return static_cast<std::size_t>(row) * g.columns + col;
    };
    constexpr double kInf = std::numeric_limits<double>::infinity();
    std::vector<Eigen::AlignedBox2d> extent(cells);
    for (std::size_t i = 0; i < mesh_.vertices.size(); ++i) extent[cell_of(i)].extend(Eigen::Vector2d(a_[i], b_[i]));

    std::vector<std::size_t> nearest(cells, mesh_.vertices.size());
    std::vector<double> nearest_d2(cells, kInf);
    std::vector<Eigen::Vector3d> normal_sum(cells, Eigen::Vector3d::Zero());
    for (std::size_t i = 0; i < mesh_.vertices.size(); ++i) {
      const std::size_t cell = cell_of(i);
      const double d2 = (Eigen::Vector2d(a_[i], b_[i]) - extent[cell].center()).squaredNorm();
      if (d2 < nearest_d2[cell]) {
        nearest_d2[cell] = d2;
        nearest[cell] = i;
      }
      if (d2 <= radius * radius) normal_sum[cell] += areas_[i] * mesh_.normals[i].cast<double>();
    }
    for (int row = 0; row < g.rows; ++row) {
      for (int k = 0; k < g.columns; ++k) {
        const int col = row % 2 == 0 ? k : g.columns - 1 - k;  // serpentine, as the hand-made plans
        const std::size_t cell = static_cast<std::size_t>(row) * g.columns + col;
        if (nearest[cell] == mesh_.vertices.size()) continue;  // no surface in this cell
        Eigen::Vector3d normal = normal_sum[cell];
        if (normal.norm() < 1e-9) normal = mesh_.normals[nearest[cell]].cast<double>();
        normal.normalize();
        // Off the surface (the piece in the cell is not convex), the nearest vertex.
        const std::size_t n = nearest[cell];
        const Eigen::Vector2d middle = nearest_d2[cell] <= radius * radius ? extent[cell].center()
                                                                           : Eigen::Vector2d(a_[n], b_[n]);
        const Eigen::Vector3d aim = map_.point(middle.x(), middle.y(), h_[n]);
        const Eigen::Vector3d z = -normal;
        const Eigen::Vector3d width = map_.along_a(middle.x());
        const Eigen::Vector3d x = (width - width.dot(z) * z).normalized();
        Eigen::Matrix3d rotation;
        rotation.col(0) = x;
        rotation.col(1) = z.cross(x);
        rotation.col(2) = z;
        PlannedField field;
        field.plan.id = static_cast<int>(out.fields.size()) + 1;
        field.plan.base_from_cam = Rigid3d(rotation, aim + request_.standoff_mm * normal);
        field.row = row;
        field.column = col;
        out.fields.push_back(std::move(field));
      }
    }
  }

  void measure_coverage(GridLayout& out) {
    const double w = request_.camera.width_px;
    const double h = request_.camera.height_px;
    const double mu = 0.5 * request_.overlap * w;
    const double mv = 0.5 * request_.overlap * h;
    std::vector<std::uint8_t> seen(mesh_.vertices.size(), 0);  // 1: in an image, 2: in an inner footprint
    for (const auto& field : out.fields) {
      auto visible = projector_.visible_vertices(ViewCamera{request_.camera, field.plan.base_from_cam.inverse()});
      for (const auto& v : visible) {
        const bool inner = v.u >= mu - 0.5 && v.u <= w - 0.5 - mu && v.v >= mv - 0.5 && v.v <= h - 0.5 - mv;
        seen[v.vertex] = std::max<std::uint8_t>(seen[v.vertex], inner ? 2 : 1);
      }
      out.visible.push_back(std::move(visible));
    }
    for (std::size_t i = 0; i < seen.size(); ++i) {
      if (seen[i] >= 1) out.covered_area += areas_[i];
      if (seen[i] == 2) out.inner_covered_area += areas_[i];
    }
  }

  void compute_coordinates() {
    a_.resize(mesh_.vertices.size());
    b_.resize(mesh_.vertices.size());
    h_.resize(mesh_.vertices.size());
    a_min_ = b_min_ = std::numeric_limits<double>::infinity();
    a_max_ = b_max_ = -std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < mesh_.vertices.size(); ++i) {
      const Eigen::Vector3d c = map_.coordinates(mesh_.vertices[i].cast<double>());
      a_[i] = c.x();
      b_[i] = c.y();
      h_[i] = c.z();
      a_min_ = std::min(a_min_, a_[i]);
      a_max_ = std::max(a_max_, a_[i]);
      b_min_ = std::min(b_min_, b_[i]);
      b_max_ = std::max(b_max_, b_[i]);
    }
  }

  const Mesh& mesh_;
  const PlanRequest& request_;
  std::vector<float> areas_;
  SurfaceMap map_;
  MeshIndex index_;
  FieldProjector projector_;
  double total_area_ = 0;
  std::vector<double> a_, b_, h_;  // vertex coordinates in map_: along the surface (a, b), off it (h)
  double a_min_, a_max_, b_min_, b_max_;
};

double depth_spread_mm(const std::vector<double>& depths) {
  double mean = 0;
  for (double d : depths) mean += d;
  mean /= static_cast<double>(depths.size());
  double sum = 0;
  for (double d : depths) sum += (d - mean) * (d - mean);
  return std::sqrt(sum / static_cast<double>(depths.size()));
}

// One reference point per image cell, each among the vertices in its cell's core,
// chosen so the set lies as far from coplanar as the surface allows. The measure is
// the spread of the points' depths along the camera's axis: what separates their
// images from those of a plane facing the camera. Unlike the set's own plane fit, it
// does not change when a point slides along a straight line of the surface (a
// cylinder's axis), so such points stay on the cell centres. Coordinate ascent from
// the vertices nearest the cell centres, which a flat part keeps.
void place_reference_points(const Mesh& mesh, const PlanRequest& request, const std::vector<VisibleVertex>& visible,
                            PlannedField& field) {
  const double w = request.camera.width_px;
  const double h = request.camera.height_px;
  const double u0 = request.point_margin * w - 0.5;
  const double v0 = request.point_margin * h - 0.5;
  const double cell_w = (1 - 2 * request.point_margin) * w / request.point_columns;
  const double cell_h = (1 - 2 * request.point_margin) * h / request.point_rows;
  const int cell_count = request.point_columns * request.point_rows;

  struct Candidate {
    const VisibleVertex* vertex;
    double centre_d2;  // squared image distance from the cell centre (px^2)
  };
  std::vector<std::vector<Candidate>> candidates(cell_count);
  std::vector<std::vector<Candidate>> outside_core(cell_count);  // used where the surface misses a cell's core
  for (const auto& v : visible) {
    const double cu = (v.u - u0) / cell_w;
    const double cv = (v.v - v0) / cell_h;
    if (cu < 0 || cv < 0 || cu >= request.point_columns || cv >= request.point_rows) continue;
    const int col = static_cast<int>(cu);
    const int row = static_cast<int>(cv);
    const double fu = cu - col - 0.5;  // -0.5 .. 0.5 within the cell
    const double fv = cv - row - 0.5;
    const bool core = std::abs(fu) <= 0.5 * kCellCore && std::abs(fv) <= 0.5 * kCellCore;
    (core ? candidates : outside_core)[row * request.point_columns + col].push_back(
        {&v, fu * fu * cell_w * cell_w + fv * fv * cell_h * cell_h});
  }
  for (int c = 0; c < cell_count; ++c) {
    if (candidates[c].empty()) candidates[c] = std::move(outside_core[c]);
  }

  std::vector<int> cells;  // the cells where the camera sees part surface
  std::vector<const VisibleVertex*> chosen;
  std::vector<double> depths;
  for (int c = 0; c < cell_count; ++c) {
    if (candidates[c].empty()) continue;
    // Sorted by distance from the cell centre: the first of equally good candidates
    // is the most central one.
    std::sort(candidates[c].begin(), candidates[c].end(),
              [](const Candidate& a, const Candidate& b) { return a.centre_d2 < b.centre_d2; });
    cells.push_back(c);
    chosen.push_back(candidates[c].front().vertex);
    depths.push_back(candidates[c].front().vertex->depth_mm);
  }
  if (chosen.size() < 4) {
    throw std::runtime_error(fmt::format(
        "field {}: the camera sees part surface in only {} of the {} reference point cells; PnP needs 4 points",
        field.plan.id, chosen.size(), cell_count));
  }

  double best = depth_spread_mm(depths);
  for (int pass = 0; pass < kPlacementPasses; ++pass) {
    bool improved = false;
    for (std::size_t k = 0; k < cells.size(); ++k) {
      const auto& list = candidates[cells[k]];
      const std::size_t stride = std::max<std::size_t>(1, list.size() / kCandidatesPerCell);
      const double kept = depths[k];
      std::vector<double> scores;
      double top = best;
      for (std::size_t j = 0; j < list.size(); j += stride) {
        depths[k] = list[j].vertex->depth_mm;
        scores.push_back(depth_spread_mm(depths));
        top = std::max(top, scores.back());
      }
      depths[k] = kept;
      if (top <= best + kMinSpreadGainMm) continue;
      for (std::size_t j = 0, n = 0; j < list.size(); j += stride, ++n) {
        if (scores[n] >= top - kMinSpreadGainMm) {
          chosen[k] = list[j].vertex;
          depths[k] = list[j].vertex->depth_mm;
          best = scores[n];
          improved = true;
          break;
        }
      }
    }
    if (!improved) break;
  }
  std::vector<Eigen::Vector3d> points;
  for (const VisibleVertex* v : chosen) points.push_back(mesh.vertices[v->vertex].cast<double>());
  const PlaneFit fit = fit_plane(points);
  field.points_depth_spread_mm = best;
  field.points_singular_value_ratio = fit.singular_value_ratio;
  field.plan.reference_points_in_part = std::move(points);
}

}  // namespace

GeneratedPlan generate_fields(const Mesh& mesh, const PlanRequest& request) {
  check_request(request);
  if (mesh.vertices.empty() || mesh.triangles.empty()) throw std::runtime_error("the mesh is empty");
  if (mesh.normals.size() != mesh.vertices.size()) throw std::runtime_error("the mesh has no vertex normals");

  GridPlanner planner(mesh, request);
  GridLayout best = planner.layout(planner.first_grid());
  // Refine along the axis that covers more until the inner footprints cover the part.
  const double tolerance = 1e-9 * planner.total_area();
  for (int i = 0; i < kMaxRefinements && best.inner_covered_area < planner.total_area() - tolerance; ++i) {
    GridLayout wider = planner.layout({best.grid.columns + 1, best.grid.rows});
    GridLayout taller = planner.layout({best.grid.columns, best.grid.rows + 1});
    best = wider.inner_covered_area >= taller.inner_covered_area ? std::move(wider) : std::move(taller);
  }
  GeneratedPlan plan;
  plan.cylinder = planner.cylinder();
  plan.columns = best.grid.columns;
  plan.rows = best.grid.rows;
  plan.footprint_width_mm = planner.footprint_width_mm();
  plan.footprint_height_mm = planner.footprint_height_mm();
  plan.covered_fraction = best.covered_area / planner.total_area();
  plan.inner_covered_fraction = best.inner_covered_area / planner.total_area();
  if (plan.inner_covered_fraction < 1 - 1e-9) {
    throw std::runtime_error(fmt::format(
        "a {} x {} grid of fields still leaves {:.3f} % of the surface outside every field's inner footprint; "
        "the part curves too much for the stand-off, or the overlap is too large",
        plan.columns, plan.rows, 100 * (1 - plan.inner_covered_fraction)));
  }
  for (std::size_t i = 0; i < best.fields.size(); ++i) {
    place_reference_points(mesh, request, best.visible[i], best.fields[i]);
  }
  plan.fields = std::move(best.fields);
  return plan;
}

}  // namespace thermocell
