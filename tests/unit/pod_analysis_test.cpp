// The POD statistics (reconstruction/pod/pod_analysis.hpp) on data drawn from known
// models: the estimates land on the truth, and the 95 % bounds cover the true a90
// in about 95 % of the studies, counted over seeds.
#include "reconstruction/pod/pod_analysis.hpp"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

using namespace thermocell::pod;

namespace {

// Sizes log-uniform over [from, to] mm.
std::vector<double> draw_sizes(std::mt19937_64& random, std::size_t n, double from, double to) {
  std::uniform_real_distribution<double> u(std::log(from), std::log(to));
  std::vector<double> sizes;
  for (std::size_t i = 0; i < n; ++i) sizes.push_back(std::exp(u(random)));
  return sizes;
}

// ln â = b0 + b1 ln a + N(0, tau); hit when â exceeds the decision threshold.
struct AhatModel {
  double b0 = 0, b1 = 1.5, tau = 0.5, decision = 5;
  double mu() const { return (std::log(decision) - b0) / b1; }
  double sigma() const { return tau / b1; }
  double a90() const { return std::exp(mu() + kZ90 * sigma()); }
};
std::vector<Observation> draw_ahat(const AhatModel& m, std::uint64_t seed, std::size_t n, double from = 1,
                                   double to = 30) {
  std::mt19937_64 random(seed);
  std::normal_distribution<double> noise(0, m.tau);
  std::vector<Observation> data;
  for (const double a : draw_sizes(random, n, from, to)) {
    const double a_hat = std::exp(m.b0 + m.b1 * std::log(a) + noise(random));
    data.push_back({a, a_hat, a_hat > m.decision});
  }
  return data;
}

// logit POD = (ln a - mu) / sigma.
struct LogitModel {
  double mu = std::log(4.0), sigma = 0.3;
  double a90() const { return std::exp(mu + std::log(9.0) * sigma); }
};
std::vector<Observation> draw_hit_miss(const LogitModel& m, std::uint64_t seed, std::size_t n, double from = 1,
                                       double to = 30) {
  std::mt19937_64 random(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<Observation> data;
  for (const double a : draw_sizes(random, n, from, to)) {
    const double pod = 1 / (1 + std::exp(-(std::log(a) - m.mu) / m.sigma));
    data.push_back({a, 0, u(random) < pod});
  }
  return data;
}

}  // namespace

TEST_CASE("POD: â vs a recovers a90, and its Wald a90/95 covers the true a90 in 95 % of studies", "[pod]") {
  const AhatModel truth;
  const AhatLimits limits{truth.decision, 1.0, 200.0};
  constexpr int kStudies = 300;
  int covered = 0, fitted = 0;
  std::vector<double> a90s;
  for (int seed = 1; seed <= kStudies; ++seed) {
    const PodFit fit = fit_ahat_vs_a(draw_ahat(truth, seed, 100), limits);
    if (!fit.a90_95) continue;
    ++fitted;
    a90s.push_back(*fit.a90);
    if (*fit.a90_95 >= truth.a90()) ++covered;
    CHECK(*fit.a90_95 > *fit.a90);
    CHECK(*fit.a50 < *fit.a90);
  }
  REQUIRE(fitted == kStudies);
  std::sort(a90s.begin(), a90s.end());
  INFO("true a90 " << truth.a90() << " mm, median estimate " << a90s[a90s.size() / 2] << ", coverage " << covered << "/"
                   << kStudies);
  CHECK(std::abs(a90s[a90s.size() / 2] / truth.a90() - 1) < 0.03);
  // The Wald bound covers a little less than it says at 100 points: over 2000
  // studies, 91.3 % (tau's maximum-likelihood estimate is low by a factor of about
  // (n - 3) / n, and ln a90's spread is 2 % wider than its delta-method SE). Within
  // 3 standard deviations of that for 300 studies (1.6 % each).
  CHECK(covered >= 0.86 * kStudies);
  CHECK(covered <= 0.97 * kStudies);
}

TEST_CASE("POD: hit/miss recovers a90, and its likelihood-ratio a90/95 covers the true a90 in 95 % of studies",
          "[pod]") {
  const LogitModel truth;
  constexpr int kStudies = 300;
  int covered = 0, fitted = 0;
  std::vector<double> a90s;
  for (int seed = 1; seed <= kStudies; ++seed) {
    const PodFit fit = fit_hit_miss(draw_hit_miss(truth, 1000 + seed, 150));
    if (!fit.a90_95) continue;
    ++fitted;
    a90s.push_back(*fit.a90);
    if (*fit.a90_95 >= truth.a90()) ++covered;
    CHECK(*fit.a90_95 > *fit.a90);
  }
  std::sort(a90s.begin(), a90s.end());
  INFO("true a90 " << truth.a90() << " mm, median estimate " << a90s[a90s.size() / 2] << ", coverage " << covered << "/"
                   << fitted);
  CHECK(fitted >= kStudies - 3);  // a study whose bound passes 30 mm by chance gives no number
  CHECK(std::abs(a90s[a90s.size() / 2] / truth.a90() - 1) < 0.05);
  // Over 2000 studies: 94.5 %. Binomial(300, 0.95): 3 standard deviations are 3.8 %.
  CHECK(covered >= 0.91 * fitted);
  CHECK(covered <= 0.99 * fitted);
}

TEST_CASE("POD: the lower bound's curve crosses 90 % at a90/95", "[pod]") {
  const PodFit ahat = fit_ahat_vs_a(draw_ahat(AhatModel{}, 7, 120), {5, 1, 200});
  const PodFit hit_miss = fit_hit_miss(draw_hit_miss(LogitModel{}, 7, 150));
  CHECK(ahat.method == "wald");
  CHECK(hit_miss.method == "likelihood_ratio");
  for (const PodFit* fit : {&ahat, &hit_miss}) {
    INFO(fit->model);
    REQUIRE(fit->a90_95);
    CHECK(*fit->pod_lower_95(*fit->a90_95) == Approx(0.9).margin(1e-4));
    CHECK(*fit->pod(*fit->a90) == Approx(0.9).margin(1e-9));
    CHECK(*fit->pod_lower_95(*fit->a90) < 0.9);
    CHECK(*fit->pod_lower_95(2 * *fit->a90_95) > 0.9);
  }
}

TEST_CASE("POD: censored signals are fitted as censored, not as measured at the limit", "[pod]") {
  // Half the signals under the noise floor: taking them at the floor flattens the
  // slope; the censored likelihood recovers it.
  const AhatModel truth{0, 1.5, 0.5, 5};
  std::vector<Observation> data = draw_ahat(truth, 42, 2000, 0.5, 10);
  const double floor = 3, saturation = 40;
  std::size_t below = 0, above = 0;
  for (const Observation& o : data) {
    below += o.a_hat <= floor;
    above += o.a_hat >= saturation;
  }
  REQUIRE(below > 500);
  REQUIRE(above > 20);
  const PodFit fit = fit_ahat_vs_a(data, {truth.decision, floor, saturation});
  REQUIRE(fit.fitted);
  CHECK(fit.left_censored == below);
  CHECK(fit.right_censored == above);
  CHECK(fit.parameters[1] == Approx(truth.b1).epsilon(0.05));
  CHECK(fit.parameters[2] == Approx(truth.tau).epsilon(0.05));
  CHECK(*fit.a90 == Approx(truth.a90()).epsilon(0.03));

  std::vector<Observation> clipped = data;
  for (Observation& o : clipped) o.a_hat = std::clamp(o.a_hat, floor * 1.0001, saturation * 0.9999);
  const PodFit naive = fit_ahat_vs_a(clipped, {truth.decision, 0, 0});
  REQUIRE(naive.fitted);
  CHECK(naive.parameters[1] < 0.85 * truth.b1);
}

TEST_CASE("POD: too few points, all misses and separated sizes give no a90/95 and say why, all hits a binomial bound",
          "[pod]") {
  const PodFit few_ahat = fit_ahat_vs_a(draw_ahat(AhatModel{}, 3, kMinimumAhatPoints - 1), {5, 1, 200});
  CHECK_FALSE(few_ahat.a90_95);
  CHECK_THAT(few_ahat.problem, Catch::Contains("too few points: 39"));
  CHECK(fit_ahat_vs_a(draw_ahat(AhatModel{}, 3, kMinimumAhatPoints), {5, 1, 200}).fitted);

  const PodFit few = fit_hit_miss(draw_hit_miss(LogitModel{}, 3, kMinimumHitMissPoints - 1));
  CHECK_FALSE(few.a90_95);
  CHECK_THAT(few.problem, Catch::Contains("too few points: 59"));

  // Every flaw found: no curve, but the binomial demonstration bounds a90/95 by the
  // 29th smallest hit.
  std::vector<Observation> all_hit = draw_hit_miss(LogitModel{}, 4, 80, 20, 30);
  for (Observation& o : all_hit) o.hit = true;
  const PodFit hit = fit_hit_miss(all_hit);
  CHECK_FALSE(hit.fitted);
  CHECK_FALSE(hit.a90);
  REQUIRE(hit.a90_95);
  CHECK(hit.method == "29_of_29");
  std::vector<double> sizes;
  for (const Observation& o : all_hit) sizes.push_back(o.size_mm);
  std::sort(sizes.begin(), sizes.end());
  CHECK(*hit.a90_95 == sizes[28]);

  std::vector<Observation> all_miss = all_hit;
  for (Observation& o : all_miss) o.hit = false;
  CHECK_THAT(fit_hit_miss(all_miss).problem, Catch::Contains("every flaw was missed"));

  // Hits and misses apart by size, with too few hits for the demonstration.
  std::vector<Observation> separated = all_hit;
  for (Observation& o : separated) o.hit = o.size_mm > sizes[60];
  const PodFit split = fit_hit_miss(separated);
  CHECK_FALSE(split.fitted);
  CHECK_FALSE(split.a90_95);
  CHECK_THAT(split.problem,
             Catch::Contains("separate hits from misses completely") && Catch::Contains("fewer than 29 hits"));

  // A signal that does not grow with size.
  std::vector<Observation> flat = draw_ahat(AhatModel{std::log(8.0), 0, 0.5, 5}, 5, 100);
  for (Observation& o : flat)
    o.a_hat = std::exp(std::log(8.0) - 0.3 * std::log(o.size_mm) + 0.1 * std::sin(o.size_mm * 17));
  CHECK_THAT(fit_ahat_vs_a(flat, {5, 0, 0}).problem, Catch::Contains("does not grow with size"));
}

TEST_CASE("POD: a band whose a90/95 lies beyond the sizes studied gives no number", "[pod]") {
  // True a90 of 7.7 mm, sizes up to 6 mm.
  const PodFit fit = fit_hit_miss(draw_hit_miss(LogitModel{}, 11, 200, 1, 6));
  CHECK_FALSE(fit.a90_95);
  CHECK_THAT(fit.problem, Catch::Contains("not reached within the sizes studied"));
  const PodFit ahat = fit_ahat_vs_a(draw_ahat(AhatModel{}, 11, 200, 1, 4), {5, 1, 200});
  CHECK_FALSE(ahat.a90_95);
  CHECK_THAT(ahat.problem, Catch::Contains("not reached within the sizes studied"));
}

TEST_CASE("POD: a size that is no positive number is refused by name", "[pod]") {
  std::vector<Observation> data = draw_hit_miss(LogitModel{}, 12, 80);
  data[5].size_mm = -1;
  CHECK_THROWS_WITH(fit_hit_miss(data), Catch::Contains("flaw size must be a positive number"));
  CHECK_THROWS_WITH(fit_ahat_vs_a(draw_ahat(AhatModel{}, 12, 80), {0, 0, 0}), Catch::Contains("decision threshold"));
}
