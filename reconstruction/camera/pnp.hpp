#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "reconstruction/camera/camera.hpp"
#include "reconstruction/geometry/geometry.hpp"
#include "reconstruction/geometry/rigid.hpp"

// Camera pose from 2D-3D correspondences (the laser reference points of a field).
// The minimal solvers work on undistorted normalised image coordinates; solve_pnp()
// wraps them with distortion, refinement, outlier rejection and error estimation.
namespace thermocell {

// The outcome of one solver: a pose or the reason there is none.
struct PnpSolution {
  bool ok = false;
  std::string failure;
  Rigid3d cam_from_part;
};

// Normalised DLT (Hartley & Zisserman, "Multiple View Geometry", 2nd ed., 4.4 and
// 7.1): centroid to the origin, mean distance sqrt(2) in the image and sqrt(3) in
// space, SVD. Needs 6 points not near a plane; refuses nearly coplanar sets.
PnpSolution solve_dlt(const std::vector<Eigen::Vector3d>& points_in_part, const std::vector<Eigen::Vector2d>& normalized);

// EPnP (Lepetit, Moreno-Noguer, Fua, IJCV 81(2), 2009) with its Gauss-Newton step on
// the betas; three control points when the points are coplanar (paper, 3.4).
PnpSolution solve_epnp(const std::vector<Eigen::Vector3d>& points_in_part,
                       const std::vector<Eigen::Vector2d>& normalized);
// The paper's first approximation alone (N = 1: the kernel's smallest vector, by
// inverse iteration, and Gauss-Newton on its one beta), with four control points or
// with the planar variant's three; a quarter of the full solution's cost.
// solve_pnp's first seed.
PnpSolution solve_epnp_first_approximation(const std::vector<Eigen::Vector3d>& points_in_part,
                                          const std::vector<Eigen::Vector2d>& normalized, bool planar = false);
// The planar variant only, also for near-planar sets (their out-of-plane part is dropped).
PnpSolution solve_epnp_planar(const std::vector<Eigen::Vector3d>& points_in_part,
                              const std::vector<Eigen::Vector2d>& normalized);

// LHM: orthogonal iteration on the object-space collinearity error (Lu, Hager,
// Mjolsness, PAMI 22(6), 2000). Without a seed it starts from the weak-perspective
// approximation, as the authors' objpose does.
PnpSolution solve_lhm(const std::vector<Eigen::Vector3d>& points_in_part, const std::vector<Eigen::Vector2d>& normalized,
                      const std::optional<Rigid3d>& seed = std::nullopt);

// PPnP: anisotropic orthogonal Procrustes (Garro, Crosilla, Fusiello, 3DIMPVT 2012).
// Without a seed the depths start at zero, as in the authors' code.
PnpSolution solve_ppnp(const std::vector<Eigen::Vector3d>& points_in_part, const std::vector<Eigen::Vector2d>& normalized,
                       const std::optional<Rigid3d>& seed = std::nullopt);

// Levenberg-Marquardt on the reprojection error in pixels, with the full camera
// model (distortion included); rotation updated on the manifold.
struct PoseRefinement {
  Rigid3d cam_from_part;
  double rms_px = 0;
  Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Zero();  // J^T J, px^-2 units
  int iterations = 0;
};
PoseRefinement refine_pose(const CameraIntrinsics& camera, const std::vector<Eigen::Vector3d>& points_in_part,
                           const std::vector<Eigen::Vector2d>& pixels, const Rigid3d& initial);

// d(pixel) / d(omega, t) of one point under cam_from_part, for R <- exp(omega) R,
// t <- t + dt (the parametrisation of refine_pose and of PnpResult::covariance).
Eigen::Matrix<double, 2, 6> projection_jacobian(const CameraIntrinsics& camera, const Rigid3d& cam_from_part,
                                                const Eigen::Vector3d& point_in_part);

enum class PnpMethod { Auto, Dlt, Epnp, Lhm, Ppnp };
std::string_view to_string(PnpMethod method);
std::optional<PnpMethod> pnp_method_from_string(std::string_view name);

struct PnpCorrespondence {
  int id = 0;
  Eigen::Vector3d point_in_part;
  Eigen::Vector2d pixel;
};

struct PnpOptions {
  PnpMethod method = PnpMethod::Auto;
  bool refine = true;
  bool reject_outlier = true;
  // Expected noise of one spot position (the spot detector's figure): sets the
  // outlier threshold (max(outlier_threshold_px, 5 sigma)) and the floor of the
  // error estimate.
  double pixel_sigma_px = 0.3;
  double outlier_threshold_px = 3.0;

  // Throws std::invalid_argument naming the member (they are set in code).
  void check() const;
};

struct PnpOutlier {
  int id = 0;
  double residual_px = 0;  // against the pose solved without it
};

struct PnpResult {
  bool ok = false;
  std::string failure;
  Rigid3d cam_from_part;
  PnpMethod method = PnpMethod::Auto;  // the solver whose pose was kept
  bool refined = false;
  double rms_px = 0;
  std::vector<double> residuals_px;  // one per input correspondence, outliers included
  std::vector<PnpOutlier> outliers;
  // 1-sigma mapping error on the part at the reference points and the corners of
  // the field's footprint (on their fitted plane), from the pose covariance.
  double est_error_mm = 0;
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();  // rotation vector (rad), t (mm)
  PlaneFit coplanarity;
};

// Coplanarity below which a set counts as planar for the solver choice.
inline constexpr double kPlanarRatio = 1e-3;
// DLT needs real depth in the point set: refused below this singular value ratio.
inline constexpr double kDltMinRatio = 0.05;

PnpResult solve_pnp(const CameraIntrinsics& camera, const std::vector<PnpCorrespondence>& correspondences,
                    const PnpOptions& options = {});

}  // namespace thermocell
