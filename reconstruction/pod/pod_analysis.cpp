#include "reconstruction/pod/pod_analysis.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numbers>

namespace thermocell::pod {
namespace {

double normal_cdf(double z) {
  return 0.5 * std::erfc(-z / std::numbers::sqrt2);
}
double normal_pdf(double z) {
  return std::exp(-0.5 * z * z) / std::sqrt(2 * std::numbers::pi);
}
double logistic(double x) {
  return x >= 0 ? 1 / (1 + std::exp(-x)) : std::exp(x) / (1 + std::exp(x));
}
// ln Phi(z) and the inverse Mills ratio phi(z) / Phi(z), stable far in the left tail
// (where Phi underflows and the ratio tends to -z).
double log_normal_cdf(double z) {
  return z > -30 ? std::log(normal_cdf(z)) : -0.5 * z * z - std::log(-z * std::sqrt(2 * std::numbers::pi));
}
double mills(double z) {
  return z > -30 ? normal_pdf(z) / normal_cdf(z) : -z;
}

// Bisection for the x in [lo, hi] where f changes sign (f(lo) and f(hi) of opposite signs).
double bisect(const std::function<double(double)>& f, double lo, double hi) {
  const bool lo_negative = f(lo) < 0;
  for (int i = 0; i < 100 && hi - lo > 1e-10 * (1 + std::abs(lo)); ++i) {
    const double mid = 0.5 * (lo + hi);
    ((f(mid) < 0) == lo_negative ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

void describe_sizes(const std::vector<Observation>& data, PodFit& fit) {
  fit.n = data.size();
  fit.smallest_mm = std::numeric_limits<double>::infinity();
  fit.largest_mm = 0;
  for (const Observation& o : data) {
    if (!(o.size_mm > 0) || !std::isfinite(o.size_mm))
      throw std::invalid_argument("POD: a flaw size must be a positive number");
    fit.smallest_mm = std::min(fit.smallest_mm, o.size_mm);
    fit.largest_mm = std::max(fit.largest_mm, o.size_mm);
    if (o.hit) ++fit.hits;
  }
  if (data.empty()) fit.smallest_mm = 0;
}

// a90/95 is stated only within the sizes studied: beyond them it would be an
// extrapolation of the model, which the handbook does not allow.
void state_a90_95(PodFit& fit, double log_a90_95) {
  if (!std::isfinite(log_a90_95) || std::exp(log_a90_95) > fit.largest_mm) {
    fit.problem = "a90/95 is not reached within the sizes studied (up to " + std::to_string(fit.largest_mm) + " mm)";
    return;
  }
  fit.a90_95 = std::exp(log_a90_95);
}

// ---- â vs a ----------------------------------------------------------------

struct Censored {
  std::vector<double> x, y;    // ln a, ln â
  std::vector<int> censoring;  // -1 left, 0 none, +1 right
  double left = 0, right = 0;  // ln of the limits
};

// The censored-regression (Tobit) log-likelihood of (b0, b1, tau) and its gradient.
double tobit_log_likelihood(const Censored& d, const Eigen::Vector3d& p, Eigen::Vector3d* gradient) {
  const double b0 = p[0], b1 = p[1], tau = p[2];
  double l = 0;
  Eigen::Vector3d g = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < d.x.size(); ++i) {
    const double mean = b0 + b1 * d.x[i];
    double d_mean = 0, d_tau = 0;
    if (d.censoring[i] == 0) {
      const double z = (d.y[i] - mean) / tau;
      l += -std::log(tau) - 0.5 * z * z - 0.5 * std::log(2 * std::numbers::pi);
      d_mean = z / tau;
      d_tau = (z * z - 1) / tau;
    } else if (d.censoring[i] < 0) {
      const double z = (d.left - mean) / tau;
      l += log_normal_cdf(z);
      d_mean = -mills(z) / tau;
      d_tau = -mills(z) * z / tau;
    } else {
      const double z = (d.right - mean) / tau;
      l += log_normal_cdf(-z);
      d_mean = mills(-z) / tau;
      d_tau = mills(-z) * z / tau;
    }
    g += Eigen::Vector3d(d_mean, d_mean * d.x[i], d_tau);
  }
  if (gradient != nullptr) *gradient = g;
  return l;
}

// The observed information: minus the Hessian, by central differences of the
// analytic gradient, symmetrised.
Eigen::Matrix3d tobit_information(const Censored& d, const Eigen::Vector3d& p) {
  Eigen::Matrix3d h;
  for (int j = 0; j < 3; ++j) {
    const double step = 1e-5 * std::max(1.0, std::abs(p[j]));
    Eigen::Vector3d up = p, down = p, g_up, g_down;
    up[j] += step;
    down[j] -= step;
    tobit_log_likelihood(d, up, &g_up);
    tobit_log_likelihood(d, down, &g_down);
    h.col(j) = (g_up - g_down) / (2 * step);
  }
  return -0.5 * (h + h.transpose());
}

// Newton's method with a backtracking line search, from the least-squares fit of
// the uncensored points; false when it does not converge.
bool maximise_tobit(const Censored& d, Eigen::Vector3d& p) {
  double l = tobit_log_likelihood(d, p, nullptr);
  for (int iteration = 0; iteration < 200; ++iteration) {
    Eigen::Vector3d g;
    tobit_log_likelihood(d, p, &g);
    if (g.norm() < 1e-8 * static_cast<double>(d.x.size())) return true;
    Eigen::Vector3d step = tobit_information(d, p).ldlt().solve(g);
    // Where the information is not positive (far from the maximum), climb the gradient.
    if (!step.allFinite() || step.dot(g) <= 0) step = g / std::max(1.0, g.norm());
    bool accepted = false;
    for (int k = 0; k < 50 && !accepted; ++k, step *= 0.5) {
      const Eigen::Vector3d q = p + step;
      if (q[2] <= 0) continue;
      const double lq = tobit_log_likelihood(d, q, nullptr);
      if (lq < l) continue;
      accepted = true;
      const bool converged = lq - l < 1e-12 * (1 + std::abs(l)) && step.norm() < 1e-9 * (1 + p.norm());
      p = q;
      l = lq;
      if (converged) return true;
    }
    // No step up from here: a maximum, unless the gradient says otherwise.
    if (!accepted) return g.norm() < 1e-4 * static_cast<double>(d.x.size());
  }
  return false;
}

// The Wald bound on ln a_p for z_p = z: mu + z sigma + z95 sd(mu + z sigma).
std::optional<double> ahat_log_bound(const PodFit& fit, double z) {
  if (!fit.fitted) return std::nullopt;
  const Eigen::Matrix2d& v = fit.mu_sigma_covariance;
  const double variance = v(0, 0) + z * z * v(1, 1) + 2 * z * v(0, 1);
  return fit.mu + z * fit.sigma + kZ95 * std::sqrt(std::max(0.0, variance));
}

}  // namespace

PodFit fit_ahat_vs_a(const std::vector<Observation>& observations, const AhatLimits& limits) {
  PodFit fit;
  fit.model = "ahat_vs_a";
  describe_sizes(observations, fit);
  if (!(limits.decision > 0)) throw std::invalid_argument("POD: the decision threshold must be positive");
  if (limits.noise_floor < 0 || limits.saturation < 0 ||
      (limits.saturation > 0 && limits.saturation <= limits.noise_floor))
    throw std::invalid_argument("POD: the censoring limits must satisfy 0 <= noise floor < saturation");
  if (fit.n < kMinimumAhatPoints) {
    fit.problem = "too few points: " + std::to_string(fit.n) + " where MIL-HDBK-1823A asks at least " +
                  std::to_string(kMinimumAhatPoints);
    return fit;
  }
  Censored d;
  d.left = limits.noise_floor > 0 ? std::log(limits.noise_floor) : -std::numeric_limits<double>::infinity();
  d.right = limits.saturation > 0 ? std::log(limits.saturation) : std::numeric_limits<double>::infinity();
  for (const Observation& o : observations) {
    d.x.push_back(std::log(o.size_mm));
    int c = 0;
    if (limits.noise_floor > 0 && o.a_hat <= limits.noise_floor) c = -1;
    if (limits.saturation > 0 && o.a_hat >= limits.saturation) c = 1;
    if (c == 0 && !(o.a_hat > 0)) throw std::invalid_argument("POD: an uncensored signal must be positive");
    d.y.push_back(c == 0 ? std::log(o.a_hat) : 0);
    d.censoring.push_back(c);
    fit.left_censored += c < 0;
    fit.right_censored += c > 0;
  }
  const std::size_t uncensored = fit.n - fit.left_censored - fit.right_censored;
  if (uncensored < 3) {
    fit.problem = "only " + std::to_string(uncensored) + " signals between the noise floor and saturation";
    return fit;
  }
  // Start: least squares on the uncensored points.
  Eigen::MatrixXd x(static_cast<Eigen::Index>(uncensored), 2);
  Eigen::VectorXd y(static_cast<Eigen::Index>(uncensored));
  Eigen::Index row = 0;
  for (std::size_t i = 0; i < d.x.size(); ++i) {
    if (d.censoring[i] != 0) continue;
    x.row(row) << 1, d.x[i];
    y[row++] = d.y[i];
  }
  const Eigen::Vector2d ls = x.colPivHouseholderQr().solve(y);
  const double residual = std::sqrt(std::max(1e-6, (y - x * ls).squaredNorm() / static_cast<double>(uncensored)));
  Eigen::Vector3d p(ls[0], ls[1], residual);
  if (!p.allFinite() || !maximise_tobit(d, p)) {
    fit.problem = "the censored regression did not converge";
    return fit;
  }
  const Eigen::Matrix3d covariance = tobit_information(d, p).inverse();
  fit.parameters = p;
  fit.covariance = covariance;
  if (!covariance.allFinite() || covariance.diagonal().minCoeff() <= 0) {
    fit.problem = "the fit's covariance is singular";
    return fit;
  }
  const double b0 = p[0], b1 = p[1], tau = p[2];
  if (b1 <= 0) {
    fit.problem = "the signal does not grow with size (slope " + std::to_string(b1) + ")";
    return fit;
  }
  fit.fitted = true;
  fit.mu = (std::log(limits.decision) - b0) / b1;
  fit.sigma = tau / b1;
  fit.a50 = std::exp(fit.mu);
  fit.a90 = std::exp(fit.mu + kZ90 * fit.sigma);
  // Delta method: (mu, sigma) from (b0, b1, tau).
  Eigen::Matrix<double, 2, 3> j;
  j << -1 / b1, -fit.mu / b1, 0, 0, -fit.sigma / b1, 1 / b1;
  fit.mu_sigma_covariance = j * covariance * j.transpose();
  state_a90_95(fit, *ahat_log_bound(fit, kZ90));
  if (fit.a90_95) fit.method = "wald";
  return fit;
}

// ---- hit/miss ----------------------------------------------------------------

namespace {

double logit_log_likelihood(const std::vector<Observation>& data, double b0, double b1) {
  double l = 0;
  for (const Observation& o : data) {
    const double eta = b0 + b1 * std::log(o.size_mm);
    // ln p = -ln(1 + e^-eta), ln (1 - p) = -ln(1 + e^eta), without overflow.
    const double log1pexp_eta = eta > 0 ? eta + std::log1p(std::exp(-eta)) : std::log1p(std::exp(eta));
    l += o.hit ? eta - log1pexp_eta : -log1pexp_eta;
  }
  return l;
}

// The largest log-likelihood with the linear predictor held at `eta` for ln a = x:
// b0 = eta - b1 x, over b1 (concave in b1: Newton with halving from `b1`).
double profile_log_likelihood(const std::vector<Observation>& data, double x, double eta, double b1) {
  double l = logit_log_likelihood(data, eta - b1 * x, b1);
  for (int iteration = 0; iteration < 100; ++iteration) {
    double d1 = 0, d2 = 0;
    for (const Observation& o : data) {
      const double dx = std::log(o.size_mm) - x;
      const double p = logistic(eta + b1 * dx);
      d1 += ((o.hit ? 1 : 0) - p) * dx;
      d2 -= p * (1 - p) * dx * dx;
    }
    if (d2 >= 0 || std::abs(d1) < 1e-10) break;
    double step = -d1 / d2;
    bool moved = false;
    for (int k = 0; k < 40; ++k, step *= 0.5) {
      const double candidate = std::clamp(b1 + step, -1e3, 1e3);
      const double lc = logit_log_likelihood(data, eta - candidate * x, candidate);
      if (lc >= l) {
        moved = std::abs(candidate - b1) > 1e-12;
        b1 = candidate;
        l = lc;
        break;
      }
    }
    if (!moved) break;
  }
  return l;
}

}  // namespace

PodFit fit_hit_miss(const std::vector<Observation>& observations) {
  PodFit fit;
  fit.model = "hit_miss_logit";
  describe_sizes(observations, fit);
  if (fit.n < kMinimumHitMissPoints) {
    fit.problem = "too few points: " + std::to_string(fit.n) + " where MIL-HDBK-1823A asks at least " +
                  std::to_string(kMinimumHitMissPoints);
    return fit;
  }
  if (fit.hits == 0) {
    fit.problem = "every flaw was missed";
    return fit;
  }
  double largest_miss = 0, smallest_hit = std::numeric_limits<double>::infinity();
  std::vector<double> hit_sizes;
  for (const Observation& o : observations) {
    if (o.hit) {
      smallest_hit = std::min(smallest_hit, o.size_mm);
      hit_sizes.push_back(o.size_mm);
    } else {
      largest_miss = std::max(largest_miss, o.size_mm);
    }
  }
  if (largest_miss < smallest_hit) {
    // The likelihood grows without bound as the slope does: no curve to fit. The
    // binomial demonstration still bounds a90/95 from the hits.
    const std::string why = fit.hits == fit.n ? std::string("every flaw was found")
                                              : "the sizes separate hits from misses completely (misses up to " +
                                                    std::to_string(largest_miss) + " mm, hits from " +
                                                    std::to_string(smallest_hit) + " mm)";
    if (hit_sizes.size() < kBinomialDemonstrationHits) {
      fit.problem = why + ", and fewer than " + std::to_string(kBinomialDemonstrationHits) + " hits bound a90/95";
      return fit;
    }
    std::nth_element(hit_sizes.begin(), hit_sizes.begin() + (kBinomialDemonstrationHits - 1), hit_sizes.end());
    fit.a90_95 = hit_sizes[kBinomialDemonstrationHits - 1];
    fit.method = "29_of_29";
    return fit;
  }
  // Newton-Raphson (iteratively reweighted least squares) from a flat curve at the hit rate.
  Eigen::Vector2d b(std::log(static_cast<double>(fit.hits) / static_cast<double>(fit.n - fit.hits)), 0);
  Eigen::Matrix2d information = Eigen::Matrix2d::Zero();
  double l = logit_log_likelihood(observations, b[0], b[1]);
  bool converged = false;
  for (int iteration = 0; iteration < 100 && !converged; ++iteration) {
    Eigen::Vector2d g = Eigen::Vector2d::Zero();
    information.setZero();
    for (const Observation& o : observations) {
      const double x = std::log(o.size_mm);
      const double p = logistic(b[0] + b[1] * x);
      const Eigen::Vector2d row(1, x);
      g += ((o.hit ? 1 : 0) - p) * row;
      information += p * (1 - p) * row * row.transpose();
    }
    Eigen::Vector2d step = information.ldlt().solve(g);
    for (int k = 0; k < 40; ++k, step *= 0.5) {
      const double lc = logit_log_likelihood(observations, b[0] + step[0], b[1] + step[1]);
      if (lc >= l) {
        converged = lc - l < 1e-12 * (1 + std::abs(l)) && step.norm() < 1e-9;
        b += step;
        l = lc;
        break;
      }
    }
    if (g.norm() < 1e-9) converged = true;
  }
  fit.parameters = b;
  fit.covariance = information.inverse();
  if (!converged || !fit.covariance.allFinite()) {
    fit.problem = "the logit fit did not converge";
    return fit;
  }
  if (b[1] <= 0) {
    fit.problem = "the hits do not grow with size (slope " + std::to_string(b[1]) + ")";
    return fit;
  }
  fit.fitted = true;
  fit.data = observations;
  fit.mu = -b[0] / b[1];
  fit.sigma = 1 / b[1];
  const double logit90 = std::log(9.0);
  fit.a50 = std::exp(fit.mu);
  fit.a90 = std::exp(fit.mu + logit90 * fit.sigma);
  // The likelihood-ratio bound: the largest ln a90 whose profile deviance is within
  // the criterion, searched between the estimate and the largest size studied.
  const auto deviance = [&](double x) {
    return 2 * (l - profile_log_likelihood(observations, x, logit90, b[1])) - kChi2OneSided95;
  };
  const double from = std::log(*fit.a90), to = std::log(fit.largest_mm);
  if (from >= to || deviance(to) <= 0) {
    state_a90_95(fit, std::numeric_limits<double>::infinity());
  } else {
    state_a90_95(fit, bisect(deviance, from, to));
  }
  if (fit.a90_95) fit.method = "likelihood_ratio";
  return fit;
}

std::optional<double> PodFit::pod(double size_mm) const {
  if (!fitted || !(size_mm > 0)) return std::nullopt;
  const double z = (std::log(size_mm) - mu) / sigma;
  return model == "ahat_vs_a" ? normal_cdf(z) : logistic(z);
}

std::optional<double> PodFit::pod_lower_95(double size_mm) const {
  if (!fitted || !(size_mm > 0)) return std::nullopt;
  const double x = std::log(size_mm);
  if (model == "ahat_vs_a") {
    // ln a_p,95 grows with z_p: the z whose bound is x.
    constexpr double kZ = 8;
    if (x <= *ahat_log_bound(*this, -kZ)) return 0.0;
    if (x >= *ahat_log_bound(*this, kZ)) return 1.0;
    return normal_cdf(bisect([&](double z) { return *ahat_log_bound(*this, z) - x; }, -kZ, kZ));
  }
  // The lowest linear predictor at x whose profile deviance is within the criterion.
  const double l = logit_log_likelihood(data, parameters[0], parameters[1]);
  const double best = parameters[0] + parameters[1] * x;
  const auto deviance = [&](double eta) {
    return 2 * (l - profile_log_likelihood(data, x, eta, parameters[1])) - kChi2OneSided95;
  };
  double lo = best - 1;
  for (int k = 0; k < 30 && deviance(lo) <= 0; ++k) lo = best - 2 * (best - lo);
  if (deviance(lo) <= 0) return 0.0;
  return logistic(bisect(deviance, lo, best));
}

}  // namespace thermocell::pod
