#include <Eigen/Dense>
#include <array>
#include <cmath>
#include <limits>
#include <optional>

#include "reconstruction/camera/pnp.hpp"

namespace thermocell {
namespace {

double normalized_reprojection_error(const Rigid3d& cam_from_part, const std::vector<Eigen::Vector3d>& points,
                                     const std::vector<Eigen::Vector2d>& image) {
  double sum = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d p = cam_from_part * points[i];
    if (p.z() <= 0) return std::numeric_limits<double>::infinity();
    sum += (p.head<2>() / p.z() - image[i]).squaredNorm();
  }
  return sum;
}

using Square12 = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 12, 12>;
using Vector12 = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 12, 1>;

// The unit eigenvector of the smallest eigenvalue of a positive semi-definite
// matrix, by inverse iteration (Golub & Van Loan, "Matrix Computations", 4th ed.,
// 8.2.2): each step shrinks the other components by lambda_1 / lambda_2. None when
// that ratio is too close to 1 for ten steps to settle: the kernel is not one vector.
std::optional<Vector12> smallest_eigenvector(const Square12& g) {
  const Eigen::Index size = g.rows();
  // The shift keeps the factorisation regular when the data are exact (lambda_1 = 0).
  const double shift = 1e-13 * g.trace();
  const Eigen::LDLT<Square12> factor(g + shift * Square12::Identity(size, size));
  Vector12 v = Vector12::Ones(size);
  v.normalize();
  for (int step = 0; step < 10; ++step) {
    Vector12 next = factor.solve(v);
    next.normalize();
    if (!next.allFinite()) return std::nullopt;
    const double change = 1 - std::abs(next.dot(v));
    v = next;
    if (change < 1e-15) return v;
  }
  return std::nullopt;
}

// EPnP with `nc` control points (4 in general position, 3 for a plane). With
// `first_approximation`, only the paper's N = 1 solution (the kernel's smallest
// vector, found by inverse iteration) is tried; where the kernel is not one vector
// the full solution runs instead.
PnpSolution epnp(const std::vector<Eigen::Vector3d>& points, const std::vector<Eigen::Vector2d>& image, bool planar,
                 bool first_approximation = false) {
  PnpSolution out;
  const std::size_t n = points.size();
  const int nc = planar ? 3 : 4;
  if (n < 4) {
    out.failure = "EPnP needs at least 4 points, got " + std::to_string(n);
    return out;
  }

  // Control points: the centroid and the principal axes scaled by their spread.
  Eigen::Vector3d c0 = Eigen::Vector3d::Zero();
  for (const auto& p : points) c0 += p;
  c0 /= static_cast<double>(n);
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : points) cov += (p - c0) * (p - c0).transpose();
  cov /= static_cast<double>(n);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> pca(cov);  // ascending eigenvalues
  const Eigen::Vector3d lambda = pca.eigenvalues().cwiseMax(0.0);
  if (lambda(1) <= 1e-12 * lambda(2)) {
    out.failure = "EPnP: the points are collinear";
    return out;
  }
  if (!planar && lambda(0) <= 1e-12 * lambda(2)) {
    out.failure = "EPnP: the points are coplanar; the planar variant applies";
    return out;
  }
  std::array<Eigen::Vector3d, 4> cw;
  cw[0] = c0;
  for (int k = 1; k < nc; ++k) cw[k] = c0 + std::sqrt(lambda(3 - k)) * pca.eigenvectors().col(3 - k);

  // Barycentric coordinates of every point in the control points.
  Eigen::MatrixXd alphas(n, nc);
  if (planar) {
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d d = points[i] - c0;
      const double a1 = d.dot(pca.eigenvectors().col(2)) / std::sqrt(lambda(2));
      const double a2 = d.dot(pca.eigenvectors().col(1)) / std::sqrt(lambda(1));
      alphas.row(static_cast<Eigen::Index>(i)) << 1 - a1 - a2, a1, a2;
    }
  } else {
    Eigen::Matrix3d b;
    b << cw[1] - c0, cw[2] - c0, cw[3] - c0;
    const Eigen::Matrix3d b_inv = b.inverse();
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d a = b_inv * (points[i] - c0);
      alphas.row(static_cast<Eigen::Index>(i)) << 1 - a.sum(), a.transpose();
    }
  }

  // M^T M accumulated row pair by row pair, in fixed-capacity storage (no heap).
  // Fixed 2 x 12 rows (zero past 3 nc) so that the product is unrolled, not a GEMM.
  Eigen::Matrix<double, 12, 12> mtm12 = Eigen::Matrix<double, 12, 12>::Zero();
  Eigen::Matrix<double, 2, 12> rows;
  for (std::size_t i = 0; i < n; ++i) {
    rows.setZero();
    for (int j = 0; j < nc; ++j) {
      const double a = alphas(static_cast<Eigen::Index>(i), j);
      rows(0, 3 * j) = a;
      rows(0, 3 * j + 2) = -a * image[i].x();
      rows(1, 3 * j + 1) = a;
      rows(1, 3 * j + 2) = -a * image[i].y();
    }
    mtm12.noalias() += rows.transpose() * rows;
  }
  const Square12 mtm = mtm12.topLeftCorner(3 * nc, 3 * nc);
  // The kernel's vectors, smallest eigenvalue first.
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 12, 4> kernel;
  int max_betas = 0;
  if (first_approximation) {
    if (const auto v = smallest_eigenvector(mtm)) {
      kernel = *v;
      max_betas = 1;
    }
  }
  if (max_betas == 0) {
    max_betas = planar ? 2 : 4;
    kernel = Eigen::SelfAdjointEigenSolver<Square12>(mtm).eigenvectors().leftCols(max_betas);  // ascending
  }

  // Distance constraints between control point pairs: |sum_k beta_k dv_k|^2 = rho.
  // Everything below has a fixed capacity (6 pairs, 4 betas): no heap, which is
  // most of what a solve costs at these sizes (tools/bench pnp).
  constexpr int kMaxPairs = 6;
  using PairVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxPairs, 1>;
  std::array<std::array<Eigen::Vector3d, 4>, kMaxPairs> dv;
  PairVector rho(nc * (nc - 1) / 2);
  Eigen::Index pairs = 0;
  for (int a = 0; a < nc; ++a) {
    for (int b = a + 1; b < nc; ++b) {
      for (int k = 0; k < max_betas; ++k) {
        const auto v = kernel.col(k);
        dv[static_cast<std::size_t>(pairs)][static_cast<std::size_t>(k)] = v.segment<3>(3 * a) - v.segment<3>(3 * b);
      }
      rho(pairs++) = (cw[static_cast<std::size_t>(a)] - cw[static_cast<std::size_t>(b)]).squaredNorm();
    }
  }
  const auto d = [&](Eigen::Index p, int k) -> const Eigen::Vector3d& {
    return dv[static_cast<std::size_t>(p)][static_cast<std::size_t>(k)];
  };

  // Linearised initialisations of the paper (its approximations for N = 1, 2, 3);
  // each gives a start for Gauss-Newton over all betas.
  const auto solve_monomials = [&](std::initializer_list<std::pair<int, int>> monomials) {
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxPairs, 5> l(pairs, static_cast<Eigen::Index>(monomials.size()));
    for (Eigen::Index p = 0; p < pairs; ++p) {
      Eigen::Index c = 0;
      for (const auto& [k, m] : monomials) l(p, c++) = (k == m ? 1.0 : 2.0) * d(p, k).dot(d(p, m));
    }
    return Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 5, 1>(l.colPivHouseholderQr().solve(rho));
  };
  std::array<Eigen::Vector4d, 4> starts;
  std::size_t start_count = 0;
  {
    Eigen::Vector4d beta = Eigen::Vector4d::Zero();
    double num = 0, den = 0;
    for (Eigen::Index p = 0; p < pairs; ++p) {
      num += rho(p) * d(p, 0).squaredNorm();
      den += d(p, 0).squaredNorm() * d(p, 0).squaredNorm();
    }
    beta(0) = std::sqrt(num / den);
    starts[start_count++] = beta;
  }
  if (max_betas >= 2) {
    const auto b = solve_monomials({{0, 0}, {0, 1}, {1, 1}});
    Eigen::Vector4d beta = Eigen::Vector4d::Zero();
    beta(0) = std::sqrt(std::abs(b(0)));
    beta(1) = (b(0) < 0) == (b(2) < 0) ? std::sqrt(std::abs(b(2))) : 0.0;
    if ((b(1) < 0) != (b(0) < 0)) beta(0) = -beta(0);
    starts[start_count++] = beta;
  }
  if (max_betas == 4) {
    const auto b3 = solve_monomials({{0, 0}, {0, 1}, {1, 1}, {0, 2}, {1, 2}});
    Eigen::Vector4d beta = Eigen::Vector4d::Zero();
    beta(0) = std::sqrt(std::abs(b3(0)));
    beta(1) = (b3(0) < 0) == (b3(2) < 0) ? std::sqrt(std::abs(b3(2))) : 0.0;
    if ((b3(1) < 0) != (b3(0) < 0)) beta(0) = -beta(0);
    beta(2) = beta(0) != 0 ? b3(3) / beta(0) : 0.0;
    starts[start_count++] = beta;
    const auto b4 = solve_monomials({{0, 0}, {0, 1}, {0, 2}, {0, 3}});
    Eigen::Vector4d beta4;
    beta4(0) = std::sqrt(std::abs(b4(0)));
    const double sign = b4(0) < 0 ? -1.0 : 1.0;
    for (int k = 1; k < 4; ++k) beta4(k) = sign * b4(k) / beta4(0);
    starts[start_count++] = beta4;
  }

  double best_error = std::numeric_limits<double>::infinity();
  std::vector<Eigen::Vector3d> in_cam(n);
  for (std::size_t s = 0; s < start_count; ++s) {
    Eigen::Vector4d beta = starts[s];
    if (!beta.allFinite()) continue;
    // Gauss-Newton on the distance residuals (paper, eq. 15), by its normal
    // equations: the 4 x 4 solve costs a tenth of a pivoting QR of J, and the
    // refinement on the reprojection error follows anyway. Five steps, as in the
    // authors' code; converged starts stop earlier. The betas not in use (two when
    // planar, three for the first approximation) get a unit diagonal and no gradient.
    for (int iteration = 0; iteration < 5; ++iteration) {
      Eigen::Matrix4d jtj = Eigen::Matrix4d::Zero();
      Eigen::Vector4d jtr = Eigen::Vector4d::Zero();
      for (int k = max_betas; k < 4; ++k) jtj(k, k) = 1;
      for (Eigen::Index p = 0; p < pairs; ++p) {
        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
        for (int k = 0; k < max_betas; ++k) sum += beta(k) * d(p, k);
        const double r = sum.squaredNorm() - rho(p);
        Eigen::Vector4d j = Eigen::Vector4d::Zero();
        for (int k = 0; k < max_betas; ++k) j(k) = 2 * sum.dot(d(p, k));
        jtj.noalias() += j * j.transpose();
        jtr += j * r;
      }
      const Eigen::Vector4d step = jtj.ldlt().solve(-jtr);
      if (!step.allFinite()) break;
      beta += step;
      if (step.norm() < 1e-12 * (1 + beta.norm())) break;
    }
    Vector12 x = Vector12::Zero(3 * nc);
    for (int k = 0; k < max_betas; ++k) x += beta(k) * kernel.col(k);
    double mean_z = 0;
    for (std::size_t i = 0; i < n; ++i) {
      in_cam[i].setZero();
      for (int c = 0; c < nc; ++c) in_cam[i] += alphas(static_cast<Eigen::Index>(i), c) * x.segment<3>(3 * c);
      mean_z += in_cam[i].z();
    }
    if (mean_z < 0) {
      for (auto& p : in_cam) p = -p;
    }
    const Rigid3d pose = align_points(points, in_cam);
    const double error = normalized_reprojection_error(pose, points, image);
    if (error < best_error) {
      best_error = error;
      out.ok = true;
      out.cam_from_part = pose;
    }
  }
  if (!out.ok) out.failure = "EPnP: no initialisation converged";
  return out;
}

}  // namespace

PnpSolution solve_epnp(const std::vector<Eigen::Vector3d>& points, const std::vector<Eigen::Vector2d>& image) {
  if (points.size() >= 3 && fit_plane(points).singular_value_ratio < kPlanarRatio) return epnp(points, image, true);
  return epnp(points, image, false);
}

PnpSolution solve_epnp_first_approximation(const std::vector<Eigen::Vector3d>& points,
                                          const std::vector<Eigen::Vector2d>& image, bool planar) {
  return epnp(points, image, planar, true);
}

PnpSolution solve_epnp_planar(const std::vector<Eigen::Vector3d>& points, const std::vector<Eigen::Vector2d>& image) {
  return epnp(points, image, true);
}

}  // namespace thermocell
