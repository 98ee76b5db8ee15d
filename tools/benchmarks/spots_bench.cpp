// tools/bench spots: sub-pixel accuracy of the spot detector against the
// Cramer-Rao lower bound of the rendered spot, its bias (peak-locking), the
// integer-peak NCC figure of the seed thesis, and time per spot.
#include <Eigen/Dense>
#include <chrono>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <random>

#include "reconstruction/spots/spots.hpp"
#include "tests/support/spot_render.hpp"
#include "tools/benchmarks/bench_output.hpp"

namespace thermocell::bench {
namespace {

constexpr int kPatch = 64;

cv::Mat render(const test::SpotSpec& s, double noise, std::mt19937_64& rng) {
  cv::Mat image = test::noisy_background(kPatch, kPatch, 1000, noise, rng);
  test::add_spot(image, s);
  return image;
}

// Fisher information of the rendered spot for (A, u, v, sigma_major, sigma_minor,
// angle, offset), or without the angle for a round spot, with unit noise.
Eigen::MatrixXd fisher(const test::SpotSpec& s, bool round) {
  const int n = round ? 5 : 7;
  std::mt19937_64 unused(0);
  const auto rendered = [&](const Eigen::VectorXd& p) {
    test::SpotSpec q = s;
    q.amplitude = p(0);
    q.u = p(1);
    q.v = p(2);
    q.sigma_major = p(3);
    q.sigma_minor = round ? p(3) : p(4);
    if (!round) q.angle_rad = p(5);
    cv::Mat image = test::noisy_background(kPatch, kPatch, p(n - 1), 0, unused);
    test::add_spot(image, q);
    return image;
  };
  Eigen::VectorXd p(n);
  if (round) {
    p << s.amplitude, s.u, s.v, s.sigma_major, 1000;
  } else {
    p << s.amplitude, s.u, s.v, s.sigma_major, s.sigma_minor, s.angle_rad, 1000;
  }
  std::vector<cv::Mat> derivatives;
  for (int k = 0; k < n; ++k) {
    const double h = 1e-4 * std::max(1.0, std::abs(p(k)));
    Eigen::VectorXd plus = p, minus = p;
    plus(k) += h;
    minus(k) -= h;
    derivatives.push_back((rendered(plus) - rendered(minus)) / (2 * h));
  }
  Eigen::MatrixXd f(n, n);
  for (int a = 0; a < n; ++a) {
    for (int b = 0; b < n; ++b) f(a, b) = derivatives[a].dot(derivatives[b]);
  }
  return f;
}

void run_case(double sigma, bool round, double snr, int trials) {
  std::mt19937_64 rng(static_cast<std::uint64_t>(sigma * 1000 + snr * 7 + (round ? 1 : 2)));
  std::uniform_real_distribution<double> frac(0, 1), angle(-1.5, 1.5);
  const double noise = 1.0;
  SpotOptions options;
  options.template_sigma_px = sigma;
  options.min_peak_snr = 3;
  std::vector<double> ex, ey, ncc_error2;
  double crlb_variance = 0;
  int crlb_samples = 0;
  int missed = 0;
  double seconds = 0;
  for (int t = 0; t < trials; ++t) {
    test::SpotSpec s;
    s.u = 31 + frac(rng);
    s.v = 31 + frac(rng);
    s.sigma_major = round ? sigma : 1.6 * sigma;
    s.sigma_minor = sigma;
    s.angle_rad = round ? 0 : angle(rng);
    s.amplitude = snr * noise;
    // The background is known (the mean of many projector-off frames), so the
    // spot frame's noise is the only noise and the bound below applies as is.
    const cv::Mat background = test::noisy_background(kPatch, kPatch, 1000, 0, rng);
    const cv::Mat frame = render(s, noise, rng);
    const auto start = std::chrono::steady_clock::now();
    const SpotDetection d = detect_spot(frame, background, options);
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (!d.found) {
      ++missed;
      continue;
    }
    ex.push_back(d.spot.pixel.x() - s.u);
    ey.push_back(d.spot.pixel.y() - s.v);
    // The seed thesis' method: the integer NCC maximum.
    cv::Mat kernel = cv::getGaussianKernel(2 * static_cast<int>(std::ceil(3 * sigma)) + 1, sigma, CV_32F);
    cv::Mat ncc;
    cv::matchTemplate(frame - background, kernel * kernel.t(), ncc, cv::TM_CCOEFF_NORMED);
    cv::Point best;
    cv::minMaxLoc(ncc, nullptr, nullptr, nullptr, &best);
    const double half = (kernel.rows - 1) / 2.0;
    ncc_error2.push_back(std::pow(best.x + half - s.u, 2) + std::pow(best.y + half - s.v, 2));
    if (crlb_samples < 8) {  // the bound varies little with the sub-pixel position
      const Eigen::MatrixXd bound = (fisher(s, round) / (noise * noise)).inverse();
      crlb_variance += bound(1, 1) + bound(2, 2);
      ++crlb_samples;
    }
  }
  const std::string c = std::string(round ? "round" : "elliptical 1.6:1") + " sigma=" + nlohmann::json(sigma).dump() +
                        " snr=" + nlohmann::json(snr).dump();
  double sum2 = 0;
  for (std::size_t i = 0; i < ex.size(); ++i) sum2 += ex[i] * ex[i] + ey[i] * ey[i];
  const double rms = std::sqrt(sum2 / static_cast<double>(std::max<std::size_t>(1, ex.size())));
  const double crlb = std::sqrt(crlb_variance / std::max(1, crlb_samples));
  emit("spots", c, "rms_error_px", rms, "px");
  emit("spots", c, "crlb_px", crlb, "px");
  emit("spots", c, "ratio_rms_vs_crlb", rms / crlb, "ratio");
  emit("spots", c, "ncc_integer_peak_rms_px", std::sqrt(mean(ncc_error2)), "px");
  emit("spots", c, "missed", missed, "trials");
  emit("spots", c, "us_per_spot", 1e6 * seconds / trials, "us");
}

// Peak-locking: the systematic error over a grid of sub-pixel positions, no noise.
void bias_case(double sigma, bool round) {
  double worst = 0;
  std::mt19937_64 rng(5);
  SpotOptions options;
  options.template_sigma_px = sigma;
  for (int a = 0; a < 10; ++a) {
    for (int b = 0; b < 10; ++b) {
      test::SpotSpec s;
      s.u = 31 + a / 10.0;
      s.v = 31 + b / 10.0;
      s.sigma_major = round ? sigma : 1.6 * sigma;
      s.sigma_minor = sigma;
      s.angle_rad = round ? 0 : 0.7;
      s.amplitude = 100;
      const cv::Mat background = test::noisy_background(kPatch, kPatch, 1000, 0, rng);
      const SpotDetection d = detect_spot(render(s, 0, rng), background, options);
      if (!d.found) {
        worst = INFINITY;
        continue;
      }
      worst = std::max(worst, (d.spot.pixel - Eigen::Vector2d(s.u, s.v)).norm());
    }
  }
  emit("spots", std::string(round ? "round" : "elliptical 1.6:1") + " sigma=" + nlohmann::json(sigma).dump(),
       "max_bias_px", worst, "px");
}

}  // namespace

int run_spots_bench(int trials) {
  for (double sigma : {0.8, 1.5, 3.0}) {
    for (bool round : {true, false}) {
      bias_case(sigma, round);
      for (double snr : {5.0, 10.0, 30.0, 100.0, 300.0}) run_case(sigma, round, snr, trials);
    }
  }
  return 0;
}

}  // namespace thermocell::bench
