#include "reconstruction/camera/pnp.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "core/enum_names.hpp"

namespace thermocell {
namespace {

// Below this coplanarity a point set has the two-fold "flip" ambiguity of planar
// targets seen from afar (Schweighofer & Pinz, PAMI 28(12), 2006), so the mirrored
// pose is tried as well.
constexpr double kFlipAmbiguityRatio = 0.1;

struct PointSet {
  std::vector<int> ids;
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> pixels;
  std::vector<Eigen::Vector2d> normalized;
};

PointSet without(const PointSet& all, std::size_t skip) {
  PointSet out;
  for (std::size_t i = 0; i < all.ids.size(); ++i) {
    if (i == skip) continue;
    out.ids.push_back(all.ids[i]);
    out.points.push_back(all.points[i]);
    out.pixels.push_back(all.pixels[i]);
    out.normalized.push_back(all.normalized[i]);
  }
  return out;
}

double reprojection_cost(const CameraIntrinsics& camera, const Rigid3d& pose, const PointSet& set) {
  double sum = 0;
  for (std::size_t i = 0; i < set.points.size(); ++i) {
    const Eigen::Vector3d x = pose * set.points[i];
    if (x.z() <= 0) return std::numeric_limits<double>::infinity();
    sum += (project(camera, x) - set.pixels[i]).squaredNorm();
  }
  return sum;
}

// The other local minimum of a flat point set: the plane tilted the other way
// about the line of sight through its centroid.
Rigid3d mirrored(const Rigid3d& cam_from_part, const PlaneFit& plane) {
  const Eigen::Vector3d centre = cam_from_part * plane.centroid;
  const Eigen::Vector3d sight = centre.normalized();
  const Eigen::Vector3d normal = cam_from_part.rotation() * plane.normal;
  const Eigen::Vector3d flipped = 2 * normal.dot(sight) * sight - normal;
  const Eigen::Matrix3d tilt = Eigen::Quaterniond::FromTwoVectors(normal, flipped).toRotationMatrix();
  const Eigen::Matrix3d r = tilt * cam_from_part.rotation_matrix();
  return Rigid3d(r, centre - r * plane.centroid);
}

struct Candidate {
  PnpMethod method;
  Rigid3d seed;
};

std::vector<Candidate> candidates(PnpMethod method, const PointSet& set,
                                  const PlaneFit& plane, std::string& failure) {
  std::vector<Candidate> out;
  const auto add = [&](PnpMethod m, const PnpSolution& s) {
    if (s.ok) {
      out.push_back({m, s.cam_from_part});
    } else if (failure.empty()) {
      failure = s.failure;
    }
  };
  switch (method) {
    case PnpMethod::Dlt: add(method, solve_dlt(set.points, set.normalized)); break;
    case PnpMethod::Epnp: add(method, solve_epnp(set.points, set.normalized)); break;
    case PnpMethod::Lhm: add(method, solve_lhm(set.points, set.normalized)); break;
    case PnpMethod::Ppnp: add(method, solve_ppnp(set.points, set.normalized)); break;
    case PnpMethod::Auto: {
      // Every closed-form solver that suits the geometry, and for flat sets the
      // mirrored pose of each; the refinement then keeps the lowest reprojection
      // error. LHM and PPnP seeded from these end, after refinement, in the same
      // minimum at 10-100 times the cost (tools/bench pnp), so they are not run here.
      if (set.points.size() >= 6 && plane.singular_value_ratio >= kDltMinRatio) {
        add(PnpMethod::Dlt, solve_dlt(set.points, set.normalized));
      }
      // Four control points need depth in the set; on a nearly flat one the planar
      // variant and its mirror seed better (and cost a third).
      if (plane.singular_value_ratio >= kDltMinRatio) add(PnpMethod::Epnp, solve_epnp(set.points, set.normalized));
      if (plane.singular_value_ratio < kFlipAmbiguityRatio) {
        add(PnpMethod::Epnp, solve_epnp_planar(set.points, set.normalized));
        const std::size_t closed_form = out.size();
        for (std::size_t i = 0; i < closed_form; ++i) out.push_back({out[i].method, mirrored(out[i].seed, plane)});
      }
      if (!out.empty()) failure.clear();
      break;
    }
  }
  return out;
}

struct Solved {
  bool ok = false;
  std::string failure;
  Rigid3d pose;
  PnpMethod method = PnpMethod::Auto;
  double cost = std::numeric_limits<double>::infinity();
  Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Zero();
};

// Seeds tried only when the first ones leave a residual the spot noise cannot
// explain: a start that ignores the closed forms (LHM from weak perspective) and
// the mirrored pose of every seed, flat set or not.
std::vector<Candidate> fallback_candidates(const PointSet& set, const PlaneFit& plane,
                                           const std::vector<Candidate>& first) {
  std::vector<Candidate> out;
  if (const PnpSolution lhm = solve_lhm(set.points, set.normalized); lhm.ok) out.push_back({PnpMethod::Lhm, lhm.cam_from_part});
  for (const Candidate& c : first) {
    if (plane.singular_value_ratio >= kFlipAmbiguityRatio) out.push_back({c.method, mirrored(c.seed, plane)});
  }
  return out;
}

Solved solve_set(const CameraIntrinsics& camera, const PointSet& set, const PlaneFit& plane, const PnpOptions& options) {
  Solved out;
  std::string failure;
  const auto try_candidates = [&](const std::vector<Candidate>& list) {
    for (const Candidate& c : list) {
      Rigid3d pose = c.seed;
      Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Zero();
      double cost = 0;
      if (options.refine) {
        const PoseRefinement refined = refine_pose(camera, set.points, set.pixels, c.seed);
        pose = refined.cam_from_part;
        information = refined.information;
        cost = refined.rms_px * refined.rms_px * static_cast<double>(set.points.size());
      } else {
        for (const auto& p : set.points) {
          const Eigen::Matrix<double, 2, 6> j = projection_jacobian(camera, pose, p);
          information += j.transpose() * j;
        }
        cost = reprojection_cost(camera, pose, set);
      }
      if (cost < out.cost) out = {true, "", pose, c.method, cost, information};
    }
  };
  // Chi-square check on the best pose: with 2n - 6 degrees of freedom a cost above
  // 3 (2n - 6) sigma^2 happens by chance far less than once in a thousand fields.
  const double dof = std::max(1.0, 2.0 * static_cast<double>(set.points.size()) - 6.0);
  const double sigma2 = options.pixel_sigma_px * options.pixel_sigma_px;
  const bool automatic = options.method == PnpMethod::Auto && options.refine;
  // The quick seeds first. Six or more points well off a plane have one minimum of
  // the reprojection error near EPnP's first approximation; a flat set has two, the
  // planar EPnP pose's (its first approximation from six points on) and its
  // mirror's. Refined, a pose that passes the check is the minimum the full list of
  // seeds below would end in again, at three to six times the cost (tools/bench pnp).
  if (automatic) {
    const double ratio = plane.singular_value_ratio;
    if (set.points.size() >= 6 && ratio >= kFlipAmbiguityRatio) {
      if (const PnpSolution s = solve_epnp_first_approximation(set.points, set.normalized); s.ok) {
        try_candidates({{PnpMethod::Epnp, s.cam_from_part}});
      }
    } else if (ratio < kFlipAmbiguityRatio) {
      const bool first_approximation = set.points.size() >= 6;
      if (const PnpSolution s = first_approximation ? solve_epnp_first_approximation(set.points, set.normalized, true)
                                                    : solve_epnp_planar(set.points, set.normalized);
          s.ok) {
        try_candidates({{PnpMethod::Epnp, s.cam_from_part}});
        // The second minimum lies near the mirrored pose only where the view is
        // close enough to affine for both to explain the points; where the mirror
        // reprojects a hundred times worse than the noise allows, refining it cannot
        // end in a pose that explains them better (tools/bench pnp: same errors).
        if (out.ok) {
          const Rigid3d mirror = mirrored(out.pose, plane);
          if (reprojection_cost(camera, mirror, set) <= 100 * 3 * dof * sigma2) {
            try_candidates({{PnpMethod::Epnp, mirror}});
          }
        }
      }
    }
    if (out.ok && out.cost <= 3 * dof * sigma2) return out;
  }
  const std::vector<Candidate> first = candidates(options.method, set, plane, failure);
  try_candidates(first);
  if (automatic && (!out.ok || out.cost > 3 * dof * sigma2)) {
    try_candidates(fallback_candidates(set, plane, first));
  }
  if (!out.ok) out.failure = failure.empty() ? "no solver produced a pose in front of the camera" : failure;
  return out;
}

double estimated_error_mm(const CameraIntrinsics& camera, const Rigid3d& pose, const PlaneFit& plane,
                          const std::vector<Eigen::Vector3d>& points, const Eigen::Matrix<double, 6, 6>& covariance) {
  std::vector<Eigen::Vector3d> probes = points;  // in part coordinates
  // The corners of the image, back-projected onto the points' plane: the footprint.
  const Rigid3d part_from_cam = pose.inverse();
  const Eigen::Vector3d normal_in_cam = pose.rotation() * plane.normal;
  const Eigen::Vector3d centre_in_cam = pose * plane.centroid;
  const double w = camera.width_px - 1;
  const double h = camera.height_px - 1;
  for (const Eigen::Vector2d& corner : {Eigen::Vector2d(0, 0), Eigen::Vector2d(w, 0), Eigen::Vector2d(0, h),
                                       Eigen::Vector2d(w, h)}) {
    const auto ray = undistort_pixel(camera, corner);
    if (!ray) continue;
    const Eigen::Vector3d d(ray->x(), ray->y(), 1.0);
    const double denominator = normal_in_cam.dot(d);
    if (std::abs(denominator) < 1e-9) continue;
    const double s = normal_in_cam.dot(centre_in_cam) / denominator;
    if (s > 0) probes.push_back(part_from_cam * (s * d));
  }
  double worst = 0;
  const double focal = 0.5 * (camera.fx + camera.fy);
  for (const auto& p : probes) {
    const Eigen::Vector3d x = pose * p;
    const Eigen::Matrix<double, 2, 6> j = projection_jacobian(camera, pose, p);
    const double sigma_px = std::sqrt((j * covariance * j.transpose()).trace());
    // A pixel at depth z covers z / f on a surface facing the camera, more when tilted.
    const double incidence = std::max(0.05, std::abs(normal_in_cam.dot(x.normalized())));
    worst = std::max(worst, sigma_px * x.z() / focal / incidence);
  }
  return worst;
}

}  // namespace

constexpr std::string_view kPnpMethodNames[] = {"auto", "dlt", "epnp", "lhm", "ppnp"};

std::string_view to_string(PnpMethod method) {
  return name_at(kPnpMethodNames, method);
}

std::optional<PnpMethod> pnp_method_from_string(std::string_view name) { return enum_from_string(name, PnpMethod::Ppnp); }

void PnpOptions::check() const {
  if (!(pixel_sigma_px > 0)) throw std::invalid_argument("PnpOptions: pixel_sigma_px must be above 0");
  if (!(outlier_threshold_px > 0)) throw std::invalid_argument("PnpOptions: outlier_threshold_px must be above 0");
}

PnpResult solve_pnp(const CameraIntrinsics& camera, const std::vector<PnpCorrespondence>& correspondences,
                    const PnpOptions& options) {
  options.check();
  PnpResult result;
  result.method = options.method;
  result.refined = options.refine;
  if (correspondences.size() < 4) {
    result.failure = "need at least 4 correspondences, got " + std::to_string(correspondences.size());
    return result;
  }
  PointSet all;
  all.ids.reserve(correspondences.size());
  all.points.reserve(correspondences.size());
  all.pixels.reserve(correspondences.size());
  all.normalized.reserve(correspondences.size());
  for (const auto& c : correspondences) {
    if (!c.point_in_part.allFinite() || !c.pixel.allFinite()) {
      result.failure = "point " + std::to_string(c.id) + " has a coordinate that is not a finite number";
      return result;
    }
    if (std::find(all.ids.begin(), all.ids.end(), c.id) != all.ids.end()) {
      result.failure = "point id " + std::to_string(c.id) + " appears twice";
      return result;
    }
    const auto normalized = undistort_pixel(camera, c.pixel);
    if (!normalized) {
      result.failure = "pixel of point " + std::to_string(c.id) + " cannot be undistorted (outside the lens model)";
      return result;
    }
    all.ids.push_back(c.id);
    all.points.push_back(c.point_in_part);
    all.pixels.push_back(c.pixel);
    all.normalized.push_back(*normalized);
  }
  result.coplanarity = fit_plane(all.points);
  if (result.coplanarity.singular_values[1] < 1e-9 * std::max(1.0, result.coplanarity.singular_values[0])) {
    result.failure = "the reference points are collinear: no pose follows from them";
    return result;
  }

  Solved solved = solve_set(camera, all, result.coplanarity, options);
  PlaneFit kept_plane = result.coplanarity;
  if (!solved.ok) {
    result.failure = solved.failure;
    return result;
  }
  PointSet kept = all;
  const double threshold = std::max(options.outlier_threshold_px, 5 * options.pixel_sigma_px);
  const auto worst_residual = [&](const Rigid3d& pose, const PointSet& set) {
    double worst = 0;
    for (std::size_t i = 0; i < set.points.size(); ++i) {
      worst = std::max(worst, (project(camera, pose * set.points[i]) - set.pixels[i]).norm());
    }
    return worst;
  };
  // Leave-one-out: with one gross outlier the pose without it fits the rest within
  // the threshold and predicts the outlier far off (needs 5 points left).
  if (options.reject_outlier && all.points.size() >= 6 && worst_residual(solved.pose, all) > threshold) {
    double best_rest = std::numeric_limits<double>::infinity();
    std::size_t best_skip = 0;
    Solved best;
    PlaneFit best_plane;
    for (std::size_t skip = 0; skip < all.points.size(); ++skip) {
      const PointSet rest = without(all, skip);
      const PlaneFit plane = fit_plane(rest.points);
      const Solved s = solve_set(camera, rest, plane, options);
      if (s.ok && s.cost < best_rest) {
        best_rest = s.cost;
        best_skip = skip;
        best = s;
        best_plane = plane;
      }
    }
    if (best.ok) {
      const PointSet rest = without(all, best_skip);
      const double left_out =
          (project(camera, best.pose * all.points[best_skip]) - all.pixels[best_skip]).norm();
      if (worst_residual(best.pose, rest) <= threshold && left_out > threshold) {
        result.outliers.push_back({all.ids[best_skip], left_out});
        solved = best;
        kept = rest;
        kept_plane = best_plane;
      }
    }
  }

  result.ok = true;
  result.cam_from_part = solved.pose;
  result.method = solved.method;
  result.residuals_px.reserve(all.points.size());
  for (std::size_t i = 0; i < all.points.size(); ++i) {
    result.residuals_px.push_back((project(camera, solved.pose * all.points[i]) - all.pixels[i]).norm());
  }
  const double n = static_cast<double>(kept.points.size());
  result.rms_px = std::sqrt(solved.cost / n);
  const double dof = 2 * n - 6;
  const double sigma2 = std::max(dof > 0 ? solved.cost / dof : 0.0, options.pixel_sigma_px * options.pixel_sigma_px);
  // The information is positive definite for any pose that four points not on a line
  // fix; the pseudo-inverse is for the degenerate rest.
  const Eigen::LLT<Eigen::Matrix<double, 6, 6>> cholesky(solved.information);
  if (cholesky.info() == Eigen::Success) {
    result.covariance = sigma2 * cholesky.solve(Eigen::Matrix<double, 6, 6>::Identity());
  } else {
    const Eigen::CompleteOrthogonalDecomposition<Eigen::Matrix<double, 6, 6>> inverse(solved.information);
    result.covariance = sigma2 * inverse.pseudoInverse();
  }
  result.est_error_mm =
      estimated_error_mm(camera, solved.pose, kept_plane, kept.points, result.covariance);
  return result;
}

}  // namespace thermocell
