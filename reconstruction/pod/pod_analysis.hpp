#pragma once

#include <Eigen/Core>

#include <optional>
#include <string>
#include <vector>

// Probability of detection as MIL-HDBK-1823A (2009) states it, for one flaw kind
// and depth band at a time:
//   - â vs a (section 4): ln â = b0 + b1 ln a + e, e ~ N(0, tau^2), fitted by
//     maximum likelihood with â left-censored at the noise floor and right-censored
//     at saturation. POD(a) = P(â > â_dec) = Phi((ln a - mu) / sigma) with
//     mu = (ln â_dec - b0) / b1 and sigma = tau / b1. The 95 % bound on a_p is the
//     Wald bound on ln a_p = mu + z_p sigma, its variance by the delta method from
//     the fit's covariance (the inverse of the observed information).
//   - hit/miss (section 5): logit POD = b0 + b1 ln a, fitted by maximum likelihood.
//     The 95 % bound on a90 is the likelihood-ratio bound: the largest ln a90 whose
//     profile deviance stays within chi^2(1 dof, 0.90) = 2.706, the handbook's
//     one-sided 95 % criterion.
// Where every flaw of a hit/miss band was found, or its sizes separate hits from
// misses, no curve can be fitted; its a90/95 is then bounded by the binomial rule
// of the handbook's demonstration (29 of 29): with POD non-decreasing in size, 29
// hits at sizes up to a* happen with probability under 0.9^29 < 0.05 unless
// POD(a*) >= 0.9, so a90/95 <= a*, the 29th smallest hit.
// Both give a50, a90 and a90/95, or say why they give none: too few points (the
// handbook's minimums, 40 for â and 60 for hit/miss), every point a hit or a miss,
// sizes that separate hits from misses completely, a signal that does not grow with
// size, or a bound beyond the largest size studied.
namespace thermocell::pod {

// One flaw of a study or a reference part. `size_mm` > 0; `a_hat` in the
// detector's units (here: its signal over the layer's noise sigma).
struct Observation {
  double size_mm = 0;
  double a_hat = 0;
  bool hit = false;
};

// The handbook's minimum sample sizes (MIL-HDBK-1823A 4.5.1 and 5.5.1).
inline constexpr std::size_t kMinimumAhatPoints = 40;
inline constexpr std::size_t kMinimumHitMissPoints = 60;
// chi^2 with one degree of freedom at 0.90: the likelihood-ratio criterion of a
// one-sided 95 % bound.
inline constexpr double kChi2OneSided95 = 2.7055434540954142;
// The standard normal's 95 % and 90 % quantiles.
inline constexpr double kZ95 = 1.6448536269514722;
inline constexpr double kZ90 = 1.2815515655446004;
inline constexpr std::size_t kBinomialDemonstrationHits = 29;

struct AhatLimits {
  double decision = 0;     // â_dec: what the detector calls a hit
  double noise_floor = 0;  // â at or below it is left-censored (0: none)
  double saturation = 0;   // â at or above it is right-censored (0: none)
};

// What one model gives for one band. Sizes in mm; nothing where the study does
// not reach it, with `problem` saying why.
struct PodFit {
  std::string model;  // "ahat_vs_a" or "hit_miss_logit"
  std::size_t n = 0;
  std::size_t left_censored = 0, right_censored = 0;  // â vs a
  std::size_t hits = 0;
  double smallest_mm = 0, largest_mm = 0;  // the sizes studied
  bool fitted = false;
  // â vs a: b0, b1, tau; hit/miss: b0, b1. Their covariance from the observed information.
  Eigen::VectorXd parameters;
  Eigen::MatrixXd covariance;
  // POD(a) = F((ln a - mu) / sigma): F the normal CDF (â) or the logistic (hit/miss).
  double mu = 0, sigma = 0;
  Eigen::Matrix2d mu_sigma_covariance = Eigen::Matrix2d::Zero();  // â vs a: by the delta method
  std::optional<double> a50, a90, a90_95;
  std::string method;   // how a90/95 was found: "wald", "likelihood_ratio" or "29_of_29"
  std::string problem;  // empty when a90/95 is given
  // POD at `size_mm`, and its 95 % lower bound (the bound's curve, for the plots):
  // â vs a, the p whose Wald bound a_p,95 is `size_mm`; hit/miss, the lowest POD the
  // likelihood-ratio region allows there. Nothing for a fit that did not succeed.
  std::optional<double> pod(double size_mm) const;
  std::optional<double> pod_lower_95(double size_mm) const;

  std::vector<Observation> data;  // hit/miss: what the profile likelihood is recomputed from
};

PodFit fit_ahat_vs_a(const std::vector<Observation>& observations, const AhatLimits& limits);
PodFit fit_hit_miss(const std::vector<Observation>& observations);

}  // namespace thermocell::pod
