#include <Eigen/Dense>
#include <array>
#include <cmath>
#include <limits>

#include "reconstruction/pnp.hpp"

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

// EPnP with `nc` control points (4 in general position, 3 for a plane).
PnpSolution epnp(const std::vector<Eigen::Vector3d>& points, const std::vector<Eigen::Vector2d>& image, bool planar) {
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
  using Square12 = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 12, 12>;
  Square12 mtm = Square12::Zero(3 * nc, 3 * nc);
  Eigen::Matrix<double, 2, Eigen::Dynamic, 0, 2, 12> rows(2, 3 * nc);
  for (std::size_t i = 0; i < n; ++i) {
    rows.setZero();
    for (int j = 0; j < nc; ++j) {
      const double a = alphas(static_cast<Eigen::Index>(i), j);
      rows(0, 3 * j) = a;
      rows(0, 3 * j + 2) = -a * image[i].x();
      rows(1, 3 * j + 1) = a;
      rows(1, 3 * j + 2) = -a * image[i].y();
    }
    mtm.noalias() += rows.transpose() * rows;
  }
  const Eigen::SelfAdjointEigenSolver<Square12> kernel(mtm);  // ascending
  const int max_betas = planar ? 2 : 4;

  // Distance constraints between control point pairs: |sum_k beta_k dv_k|^2 = rho.
  std::vector<std::array<Eigen::Vector3d, 4>> dv;
  std::vector<double> rho;
  for (int a = 0; a < nc; ++a) {
    for (int b = a + 1; b < nc; ++b) {
      std::array<Eigen::Vector3d, 4> d;
      for (int k = 0; k < max_betas; ++k) {
        const auto v = kernel.eigenvectors().col(k);
        d[k] = v.segment<3>(3 * a) - v.segment<3>(3 * b);
      }
      dv.push_back(d);
      rho.push_back((cw[a] - cw[b]).squaredNorm());
    }
  }
  const auto pairs = static_cast<Eigen::Index>(rho.size());
  Eigen::VectorXd rho_v(pairs);
  for (Eigen::Index p = 0; p < pairs; ++p) rho_v(p) = rho[p];

  // Linearised initialisations of the paper (its approximations for N = 1, 2, 3);
  // each gives a start for Gauss-Newton over all betas.
  const auto coefficient = [&](Eigen::Index p, int k, int l) {
    return (k == l ? 1.0 : 2.0) * dv[p][k].dot(dv[p][l]);
  };
  const auto solve_monomials = [&](const std::vector<std::pair<int, int>>& monomials) {
    Eigen::MatrixXd l(pairs, static_cast<Eigen::Index>(monomials.size()));
    for (Eigen::Index p = 0; p < pairs; ++p) {
      for (std::size_t c = 0; c < monomials.size(); ++c) {
        l(p, static_cast<Eigen::Index>(c)) = coefficient(p, monomials[c].first, monomials[c].second);
      }
    }
    return Eigen::VectorXd(l.colPivHouseholderQr().solve(rho_v));
  };
  std::vector<Eigen::Vector4d> starts;
  {
    Eigen::Vector4d beta = Eigen::Vector4d::Zero();
    double num = 0, den = 0;
    for (Eigen::Index p = 0; p < pairs; ++p) {
      num += rho[p] * dv[p][0].squaredNorm();
      den += dv[p][0].squaredNorm() * dv[p][0].squaredNorm();
    }
    beta(0) = std::sqrt(num / den);
    starts.push_back(beta);
  }
  {
    const Eigen::VectorXd b = solve_monomials({{0, 0}, {0, 1}, {1, 1}});
    Eigen::Vector4d beta = Eigen::Vector4d::Zero();
    beta(0) = std::sqrt(std::abs(b(0)));
    beta(1) = (b(0) < 0) == (b(2) < 0) ? std::sqrt(std::abs(b(2))) : 0.0;
    if ((b(1) < 0) != (b(0) < 0)) beta(0) = -beta(0);
    starts.push_back(beta);
  }
  if (!planar) {
    const Eigen::VectorXd b3 = solve_monomials({{0, 0}, {0, 1}, {1, 1}, {0, 2}, {1, 2}});
    Eigen::Vector4d beta = Eigen::Vector4d::Zero();
    beta(0) = std::sqrt(std::abs(b3(0)));
    beta(1) = (b3(0) < 0) == (b3(2) < 0) ? std::sqrt(std::abs(b3(2))) : 0.0;
    if ((b3(1) < 0) != (b3(0) < 0)) beta(0) = -beta(0);
    beta(2) = beta(0) != 0 ? b3(3) / beta(0) : 0.0;
    starts.push_back(beta);
    const Eigen::VectorXd b4 = solve_monomials({{0, 0}, {0, 1}, {0, 2}, {0, 3}});
    Eigen::Vector4d beta4;
    beta4(0) = std::sqrt(std::abs(b4(0)));
    const double sign = b4(0) < 0 ? -1.0 : 1.0;
    for (int k = 1; k < 4; ++k) beta4(k) = sign * b4(k) / beta4(0);
    starts.push_back(beta4);
  }

  double best_error = std::numeric_limits<double>::infinity();
  for (Eigen::Vector4d beta : starts) {
    if (!beta.allFinite()) continue;
    // Gauss-Newton on the distance residuals (paper, eq. 15).
    for (int iteration = 0; iteration < 10; ++iteration) {
      Eigen::MatrixXd j(pairs, max_betas);
      Eigen::VectorXd r(pairs);
      for (Eigen::Index p = 0; p < pairs; ++p) {
        Eigen::Vector3d d = Eigen::Vector3d::Zero();
        for (int k = 0; k < max_betas; ++k) d += beta(k) * dv[p][k];
        r(p) = d.squaredNorm() - rho[p];
        for (int k = 0; k < max_betas; ++k) j(p, k) = 2 * d.dot(dv[p][k]);
      }
      const Eigen::VectorXd step = j.colPivHouseholderQr().solve(-r);
      if (!step.allFinite()) break;
      beta.head(max_betas) += step;
      if (step.norm() < 1e-14 * (1 + beta.norm())) break;
    }
    Eigen::VectorXd x = Eigen::VectorXd::Zero(3 * nc);
    for (int k = 0; k < max_betas; ++k) x += beta(k) * kernel.eigenvectors().col(k);
    std::vector<Eigen::Vector3d> in_cam(n);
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

PnpSolution solve_epnp_planar(const std::vector<Eigen::Vector3d>& points, const std::vector<Eigen::Vector2d>& image) {
  return epnp(points, image, true);
}

}  // namespace thermocell
