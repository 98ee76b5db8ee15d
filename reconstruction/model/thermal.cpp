#include "reconstruction/model/thermal.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>

namespace thermocell {

double thermal_diffusion_length_mm(double diffusivity_mm2_s, double frequency_hz) {
  return std::sqrt(diffusivity_mm2_s / (std::numbers::pi * frequency_hz));
}

double thickness_or_thick_mm(double thickness_mm, double diffusivity_mm2_s, double lowest_frequency_hz) {
  return thickness_mm > 0 ? thickness_mm : 10 * thermal_diffusion_length_mm(diffusivity_mm2_s, lowest_frequency_hz);
}

double phase_depth_mm(double diffusivity_mm2_s, double frequency_hz) {
  return 2.0 * thermal_diffusion_length_mm(diffusivity_mm2_s, frequency_hz);
}

double effusivity(double conductivity_w_mk, double diffusivity_mm2_s) {
  return conductivity_w_mk / std::sqrt(diffusivity_mm2_s * 1e-6);
}

double thermal_reflection(double effusivity_1, double effusivity_2) {
  return (effusivity_1 - effusivity_2) / (effusivity_1 + effusivity_2);
}

std::complex<double> thermal_wave_surface_response(double conductivity_w_mk, double diffusivity_mm2_s,
                                                   double frequency_hz, double depth_mm, double reflection) {
  const double mu_m = thermal_diffusion_length_mm(diffusivity_mm2_s, frequency_hz) * 1e-3;
  const std::complex<double> sigma(1 / mu_m, 1 / mu_m);
  const std::complex<double> echo = reflection * std::exp(-2.0 * sigma * (depth_mm * 1e-3));
  return 1.0 / (conductivity_w_mk * sigma) * (1.0 + echo) / (1.0 - echo);
}

std::complex<double> layered_surface_response(std::span<const ThermalLayer> layers, double frequency_hz) {
  const double omega = 2 * std::numbers::pi * frequency_hz;
  std::complex<double> below(0, 0);
  bool adiabatic = true;  // below the last slab nothing conducts: Z' is infinite
  for (auto layer = layers.rbegin(); layer != layers.rend(); ++layer) {
    if (layer->thickness_mm <= 0) {
      if (!adiabatic) below += layer->resistance_m2k_w;  // behind an adiabatic face a resistance changes nothing
      continue;
    }
    const std::complex<double> q = std::sqrt(std::complex<double>(0, omega / (layer->diffusivity_mm2_s * 1e-6)));
    const std::complex<double> kq = layer->conductivity_w_mk * q;
    const std::complex<double> th = std::tanh(q * (layer->thickness_mm * 1e-3));
    below = adiabatic ? 1.0 / (kq * th) : (below + th / kq) / (kq * th * below + 1.0);
    adiabatic = false;
  }
  return below;
}

std::span<const InsertKind> reference_inserts() {
  // Air 0.026 W/mK, 22 mm^2/s; PTFE 0.25, 0.124; FEP release film 0.2, 0.08;
  // aluminium 237, 97.
  static constexpr std::array<InsertKind, 4> kinds{{
      {"air_gap", 0.026, 22, 0.05, 0},
      {"ptfe_film", 0.25, 0.124, 0.1, 2e-4},
      {"release_film", 0.2, 0.08, 0.05, 2e-4},
      {"aluminium_foil", 237, 97, 0.02, 2e-4},
  }};
  return kinds;
}

const InsertKind* find_insert(std::string_view name) {
  for (const InsertKind& k : reference_inserts()) {
    if (k.name == name) return &k;
  }
  return nullptr;
}

std::vector<ThermalLayer> sound_stack(const Laminate& l) {
  return {{l.thickness_mm, l.conductivity_w_mk, l.diffusivity_mm2_s, 0}};
}

std::vector<ThermalLayer> insert_stack(const Laminate& l, const InsertKind& insert, double depth_mm, double thickness_mm) {
  const double film = thickness_mm > 0 ? thickness_mm : insert.thickness_mm;
  const double top = std::max(depth_mm, 1e-3);
  // At least a micrometre of laminate behind the insert: a film on the back wall
  // is a back wall.
  const double rest = std::max(l.thickness_mm - top - film, 1e-3);
  return {{top, l.conductivity_w_mk, l.diffusivity_mm2_s, 0},
          {0, 0, 0, insert.contact_resistance_m2k_w / 2},
          {film, insert.conductivity_w_mk, insert.diffusivity_mm2_s, 0},
          {0, 0, 0, insert.contact_resistance_m2k_w / 2},
          {rest, l.conductivity_w_mk, l.diffusivity_mm2_s, 0}};
}

double insert_phase_contrast_rad(const Laminate& l, const InsertKind& insert, double depth_mm, double frequency_hz) {
  const std::complex<double> sound = layered_surface_response(sound_stack(l), frequency_hz);
  const std::complex<double> flawed = layered_surface_response(insert_stack(l, insert, depth_mm), frequency_hz);
  return std::arg(flawed / sound);
}

std::vector<DepthRange> detectable_depth_ranges_mm(const Laminate& l, const InsertKind& insert,
                                                   std::span<const double> frequencies_hz,
                                                   std::span<const double> thresholds_rad) {
  constexpr double kStep = 0.05;
  std::vector<DepthRange> ranges;
  bool showing = false;
  const std::size_t n = std::min(frequencies_hz.size(), thresholds_rad.size());
  for (int step = 1; step * kStep < l.thickness_mm - insert.thickness_mm; ++step) {
    const double d = step * kStep;
    bool shows = false;
    for (std::size_t i = 0; i < n && !shows; ++i) {
      shows = std::abs(insert_phase_contrast_rad(l, insert, d, frequencies_hz[i])) >= thresholds_rad[i];
    }
    if (shows && !showing) ranges.push_back({step == 1 ? 0.0 : d, d});
    if (shows) ranges.back().to_mm = d;
    showing = shows;
  }
  return ranges;
}

double detectable_depth_mm(const Laminate& l, const InsertKind& insert, std::span<const double> frequencies_hz,
                           std::span<const double> thresholds_rad) {
  const std::vector<DepthRange> ranges = detectable_depth_ranges_mm(l, insert, frequencies_hz, thresholds_rad);
  return ranges.empty() ? 0 : ranges.back().to_mm;
}

namespace {

// The renderer works out the same transfer in its own code
// (sim/scene/lateral_heat_flow.cpp): the product reads nothing of the simulator,
// and sim_tests "[lateral]" compares the two.
// sinh(s (L - d)) / sinh(s L) = exp(-s d) (1 - exp(-2 s (L - d))) / (1 - exp(-2 s L)),
// finite where s L is large; Re s > 0 for every s^2 = kappa^2 + i w / alpha.
std::complex<double> jump_to_front(std::complex<double> s, double thickness_mm, double depth_mm) {
  return std::exp(-s * depth_mm) * (1.0 - std::exp(-2.0 * s * (thickness_mm - depth_mm))) /
         (1.0 - std::exp(-2.0 * s * thickness_mm));
}

}  // namespace

LateralCentreFactor::LateralCentreFactor(double diameter_mm, double in_plane_anisotropy) {
  const double radius = diameter_mm / 2;
  const double blur = radius / 50;
  // 32 steps per period of J1(kappa a) for Simpson's rule.
  int steps = static_cast<int>(std::ceil(6 / blur / (2 * std::numbers::pi / radius / 32)));
  steps += steps % 2;
  step_per_mm_ = 6 / blur / steps;
  // The ellipse is symmetric about both axes: a quarter of the directions suffices.
  constexpr int kDirections = 8;
  std::array<double, kDirections> rho{};
  const double sqrt_a = std::sqrt(std::max(in_plane_anisotropy, 1e-3));
  for (int t = 0; t < kDirections; ++t) {
    const double theta = (t + 0.5) * std::numbers::pi / 2 / kDirections;
    rho[static_cast<std::size_t>(t)] = radius / std::hypot(std::cos(theta) * sqrt_a, std::sin(theta));
  }
  weights_.reserve(static_cast<std::size_t>(steps) + 1);
  for (int i = 0; i <= steps; ++i) {
    const double kappa = i * step_per_mm_;
    double w = 0;
    for (const double r : rho) w += r * std::cyl_bessel_j(1.0, kappa * r);
    const double simpson = i == 0 || i == steps ? 1 : i % 2 ? 4 : 2;
    weights_.push_back(w / kDirections * std::exp(-0.5 * std::pow(kappa * blur, 2)) * simpson * step_per_mm_ / 3);
  }
}

std::complex<double> LateralCentreFactor::at(const Laminate& l, double depth_mm, double frequency_hz) const {
  const std::complex<double> q2(0, 2 * std::numbers::pi * frequency_hz / l.diffusivity_mm2_s);
  const std::complex<double> one_d = jump_to_front(std::sqrt(q2), l.thickness_mm, depth_mm);
  // Beyond kappa d = 30 the jump's short waves are gone (exp(-30)).
  const double reach = 30 / std::max(depth_mm, 1e-6);
  std::complex<double> sum(0, 0);
  for (std::size_t i = 0; i < weights_.size(); ++i) {
    const double kappa = static_cast<double>(i) * step_per_mm_;
    if (kappa > reach) break;
    sum += weights_[i] * jump_to_front(std::sqrt(kappa * kappa + q2), l.thickness_mm, depth_mm);
  }
  return sum / one_d;
}

DepthEstimate invert_depth(const Laminate& l, std::span<const double> frequencies_hz, std::span<const double> contrasts_rad,
                           std::span<const double> sigmas_rad, const DefectFootprint& footprint) {
  DepthEstimate e;
  std::vector<std::size_t> used;
  for (std::size_t i = 0; i < frequencies_hz.size() && i < contrasts_rad.size() && i < sigmas_rad.size(); ++i) {
    if (!std::isfinite(contrasts_rad[i]) || !(sigmas_rad[i] > 0)) continue;
    used.push_back(i);
    if (std::abs(contrasts_rad[i]) >= 5 * sigmas_rad[i]) ++e.frequencies_above_5_sigma;
  }
  e.constrained = e.frequencies_above_5_sigma >= 2;
  if (used.empty()) return e;
  constexpr double kStep = 0.02;
  std::vector<double> depths;
  for (int step = 1; step * kStep < l.thickness_mm - 0.05; ++step) depths.push_back(step * kStep);
  if (depths.empty()) return e;

  // The diameters tried: from half the outline's to all of it in ratios of
  // 2^(1/8); without an outline, 0: the 1D limit.
  std::vector<double> diameters{0};
  if (footprint.outline_diameter_mm > 0) {
    diameters.clear();
    for (int k = 8; k >= 0; --k) diameters.push_back(footprint.outline_diameter_mm * std::pow(2.0, -k / 8.0));
  }
  // Each kind's 1D response relative to the sound laminate, less one, per depth and
  // frequency: the lateral factor scales it.
  const std::span<const InsertKind> kinds = reference_inserts();
  const std::size_t n = depths.size(), m = used.size();
  std::vector<std::complex<double>> echo(n * kinds.size() * m);
  for (std::size_t u = 0; u < m; ++u) {
    const std::complex<double> sound = layered_surface_response(sound_stack(l), frequencies_hz[used[u]]);
    for (std::size_t k = 0; k < n; ++k) {
      for (std::size_t j = 0; j < kinds.size(); ++j) {
        echo[(k * kinds.size() + j) * m + u] =
            layered_surface_response(insert_stack(l, kinds[j], depths[k]), frequencies_hz[used[u]]) / sound - 1.0;
      }
    }
  }
  // The centre factor is smooth in depth: worked out every fifth depth and the last,
  // and between them interpolated, which keeps a defect's fit to a few tenths of a
  // second.
  std::vector<std::size_t> anchors;
  for (std::size_t k = 0; k < n; k += 5) anchors.push_back(k);
  if (anchors.back() != n - 1) anchors.push_back(n - 1);
  std::vector<std::complex<double>> factor(n * m, 1.0);
  std::vector<double> best_chi2(n, std::numeric_limits<double>::infinity());
  double overall = std::numeric_limits<double>::infinity();
  for (const double diameter : diameters) {
    if (diameter > 0) {
      const LateralCentreFactor lateral(diameter, footprint.in_plane_anisotropy);
      for (std::size_t u = 0; u < m; ++u) {
        for (const std::size_t k : anchors) factor[k * m + u] = lateral.at(l, depths[k], frequencies_hz[used[u]]);
        for (std::size_t a = 0; a + 1 < anchors.size(); ++a) {
          for (std::size_t k = anchors[a] + 1; k < anchors[a + 1]; ++k) {
            const double t = static_cast<double>(k - anchors[a]) / static_cast<double>(anchors[a + 1] - anchors[a]);
            factor[k * m + u] = (1 - t) * factor[anchors[a] * m + u] + t * factor[anchors[a + 1] * m + u];
          }
        }
      }
    }
    for (std::size_t k = 0; k < n; ++k) {
      for (std::size_t j = 0; j < kinds.size(); ++j) {
        if (depths[k] + kinds[j].thickness_mm >= l.thickness_mm) continue;
        double chi2 = 0;
        for (std::size_t u = 0; u < m; ++u) {
          const double model = -std::arg(1.0 + factor[k * m + u] * echo[(k * kinds.size() + j) * m + u]);
          chi2 += std::pow((contrasts_rad[used[u]] - model) / sigmas_rad[used[u]], 2);
        }
        best_chi2[k] = std::min(best_chi2[k], chi2);
        if (chi2 < overall) {
          overall = chi2;
          e.depth_mm = depths[k];
          e.kind = kinds[j].name;
          e.diameter_mm = diameter;
        }
      }
    }
  }
  if (!std::isfinite(overall)) return e;
  double low = e.depth_mm, high = e.depth_mm;
  for (std::size_t k = 0; k < n; ++k) {
    if (best_chi2[k] <= overall + 1) {
      low = std::min(low, depths[k]);
      high = std::max(high, depths[k]);
    }
  }
  e.valid = true;
  e.chi2 = overall;
  e.wide_enough = !(footprint.outline_diameter_mm > 0) || footprint.outline_diameter_mm >= kMinDiameterToDepth * e.depth_mm;
  e.constrained = e.constrained && e.wide_enough;
  e.uncertainty_mm = std::max(kStep, (high - low) / 2);
  return e;
}

double constant_flux_rise_k(double flux_w_m2, double effusivity_si, double seconds) {
  return seconds <= 0 ? 0 : 2 * flux_w_m2 / effusivity_si * std::sqrt(seconds / std::numbers::pi);
}

}  // namespace thermocell
