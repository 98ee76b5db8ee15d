#include "sim/scene/lateral_heat_flow.hpp"

#include <opencv2/core.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>

namespace thermocell::sim {
namespace {

// The kernel's reach, in units of its scale, and the grid's finest and largest.
constexpr double kReachScales = 6;
constexpr double kFinestSpacingMm = 0.25;  // a third of a pixel's footprint at 550 mm
constexpr int kLargestGrid = 1024;

// The lateral scale of the jump's kernel across the fibres: the depth, or the
// diffusion length where that is longer, but no more than the slab (behind an
// adiabatic back the heat spreads over the thickness at low frequencies).
double kernel_scale_mm(const Laminate& l, const LateralFootprint& f, double frequency_hz) {
  const double mu = frequency_hz > 0 ? thermal_diffusion_length_mm(l.diffusivity_mm2_s, frequency_hz) : l.thickness_mm;
  return std::max({f.depth_mm, std::min(mu, l.thickness_mm), 0.5});
}

double footprint_half_extent_mm(const LateralFootprint& f) { return f.square ? f.half_size_mm * std::numbers::sqrt2 : f.half_size_mm; }

double wave_number(int index, int n, double spacing_mm) {
  const int m = index <= n / 2 ? index : index - n;  // FFT order: 0, 1, ..., n/2, -(n/2 - 1), ..., -1
  return 2 * std::numbers::pi * m / (n * spacing_mm);
}

}  // namespace

double edge_distance_mm(const LateralFootprint& f, double a, double c) {
  return f.square ? std::max(std::abs(a), std::abs(c)) - f.half_size_mm : std::hypot(a, c) - f.half_size_mm;
}

std::complex<double> buried_jump_transfer(double thickness_mm, double diffusivity_mm2_s, double depth_mm,
                                          double kappa2_per_mm2, double frequency_hz) {
  const std::complex<double> q2(0, 2 * std::numbers::pi * frequency_hz / diffusivity_mm2_s);
  const auto transfer = [&](std::complex<double> s2) {
    const std::complex<double> s = std::sqrt(s2);
    // sinh(s (L - d)) / sinh(s L) = exp(-s d) (1 - exp(-2 s (L - d))) / (1 - exp(-2 s L)):
    // finite where s L is large. At s = 0 (a static field) the limit is (L - d) / L.
    if (std::abs(s) * thickness_mm < 1e-9) return std::complex<double>((thickness_mm - depth_mm) / thickness_mm);
    return std::exp(-s * depth_mm) * (1.0 - std::exp(-2.0 * s * (thickness_mm - depth_mm))) /
           (1.0 - std::exp(-2.0 * s * thickness_mm));
  };
  return transfer(kappa2_per_mm2 + q2) / transfer(q2);
}

double LateralContrastMap::geometric_reach_mm(const Laminate& laminate, double in_plane_anisotropy,
                                              const LateralFootprint& footprint) {
  // The widest kernel any frequency gives: the slab's thickness (or the depth).
  return footprint_half_extent_mm(footprint) +
         kReachScales * std::max({footprint.depth_mm, laminate.thickness_mm, 0.5}) *
             std::sqrt(std::max(1.0, in_plane_anisotropy));
}

LateralContrastMap::LateralContrastMap(const Laminate& laminate, double in_plane_anisotropy,
                                       const LateralFootprint& footprint, double frequency_hz) {
  const double anisotropy = std::max(in_plane_anisotropy, 1e-3);
  const double scale = kernel_scale_mm(laminate, footprint, frequency_hz);
  const double half_along = footprint_half_extent_mm(footprint) + kReachScales * scale * std::sqrt(anisotropy);
  const double half_across = footprint_half_extent_mm(footprint) + kReachScales * scale;
  // Fine enough for the edge of a shallow defect, coarse enough for a wide one's grid.
  spacing_mm_ = std::max({std::min(kFinestSpacingMm, footprint.depth_mm / 2), 0.05,
                          2 * std::max(half_along, half_across) / kLargestGrid});
  // The grid spans twice the reach: the periodic transform's copies of the defect
  // then lie a whole reach beyond each other's kernel.
  n_along_ = cv::getOptimalDFTSize(static_cast<int>(std::ceil(4 * half_along / spacing_mm_)));
  n_across_ = cv::getOptimalDFTSize(static_cast<int>(std::ceil(4 * half_across / spacing_mm_)));

  // The footprint, its edge antialiased over one cell; rows across, columns along.
  cv::Mat grid(n_across_, n_along_, CV_64FC2);
  for (int r = 0; r < n_across_; ++r) {
    const double c = (r - n_across_ / 2) * spacing_mm_;
    for (int col = 0; col < n_along_; ++col) {
      const double a = (col - n_along_ / 2) * spacing_mm_;
      const double inside = std::clamp(0.5 - edge_distance_mm(footprint, a, c) / spacing_mm_, 0.0, 1.0);
      grid.at<cv::Vec2d>(r, col) = {inside, 0};
    }
  }
  cv::dft(grid, grid, cv::DFT_COMPLEX_OUTPUT);
  for (int r = 0; r < n_across_; ++r) {
    const double kc = wave_number(r, n_across_, spacing_mm_);
    for (int col = 0; col < n_along_; ++col) {
      const double ka = wave_number(col, n_along_, spacing_mm_);
      const std::complex<double> g = buried_jump_transfer(laminate.thickness_mm, laminate.diffusivity_mm2_s,
                                                          footprint.depth_mm, anisotropy * ka * ka + kc * kc, frequency_hz);
      cv::Vec2d& v = grid.at<cv::Vec2d>(r, col);
      const std::complex<double> shaped = std::complex<double>(v[0], v[1]) * g;
      v = {shaped.real(), shaped.imag()};
    }
  }
  cv::dft(grid, grid, cv::DFT_INVERSE | cv::DFT_SCALE | cv::DFT_COMPLEX_OUTPUT);
  values_.resize(static_cast<std::size_t>(n_along_) * n_across_);
  for (int r = 0; r < n_across_; ++r) {
    for (int col = 0; col < n_along_; ++col) {
      const cv::Vec2d& v = grid.at<cv::Vec2d>(r, col);
      values_[static_cast<std::size_t>(r) * n_along_ + col] = {static_cast<float>(v[0]), static_cast<float>(v[1])};
    }
  }
}

std::complex<double> LateralContrastMap::at(double along_mm, double across_mm) const {
  const double x = along_mm / spacing_mm_ + n_along_ / 2, y = across_mm / spacing_mm_ + n_across_ / 2;
  if (!(x >= 0 && y >= 0 && x <= n_along_ - 1 && y <= n_across_ - 1)) return {};
  const int x0 = std::min(static_cast<int>(x), n_along_ - 2), y0 = std::min(static_cast<int>(y), n_across_ - 2);
  const double fx = x - x0, fy = y - y0;
  const auto value = [&](int col, int r) {
    return std::complex<double>(values_[static_cast<std::size_t>(r) * n_along_ + col]);
  };
  return (1 - fy) * ((1 - fx) * value(x0, y0) + fx * value(x0 + 1, y0)) +
         fy * ((1 - fx) * value(x0, y0 + 1) + fx * value(x0 + 1, y0 + 1));
}

}  // namespace thermocell::sim
