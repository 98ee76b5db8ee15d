#include "reconstruction/thermal.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>

namespace thermocell {

double thermal_diffusion_length_mm(double diffusivity_mm2_s, double frequency_hz) {
  return std::sqrt(diffusivity_mm2_s / (std::numbers::pi * frequency_hz));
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

double detectable_depth_mm(const Laminate& l, const InsertKind& insert, std::span<const double> frequencies_hz,
                           std::span<const double> thresholds_rad) {
  double deepest = 0;
  const std::size_t n = std::min(frequencies_hz.size(), thresholds_rad.size());
  for (int step = 1; step * 0.05 < l.thickness_mm - insert.thickness_mm; ++step) {
    const double d = step * 0.05;
    for (std::size_t i = 0; i < n; ++i) {
      if (std::abs(insert_phase_contrast_rad(l, insert, d, frequencies_hz[i])) >= thresholds_rad[i]) {
        deepest = d;
        break;
      }
    }
  }
  return deepest;
}

DepthEstimate invert_depth(const Laminate& l, std::span<const double> frequencies_hz, std::span<const double> contrasts_rad,
                           std::span<const double> sigmas_rad, double equivalent_diameter_mm) {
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
  std::vector<double> depths, best_chi2;
  double overall = std::numeric_limits<double>::infinity();
  for (int step = 1; step * kStep < l.thickness_mm - 0.05; ++step) {
    const double d = step * kStep;
    double best = std::numeric_limits<double>::infinity();
    for (const InsertKind& kind : reference_inserts()) {
      if (d + kind.thickness_mm >= l.thickness_mm) continue;
      double chi2 = 0;
      for (const std::size_t i : used) {
        const double model = -insert_phase_contrast_rad(l, kind, d, frequencies_hz[i]);
        chi2 += std::pow((contrasts_rad[i] - model) / sigmas_rad[i], 2);
      }
      best = std::min(best, chi2);
      if (chi2 < overall) {
        overall = chi2;
        e.depth_mm = d;
        e.kind = kind.name;
      }
    }
    depths.push_back(d);
    best_chi2.push_back(best);
  }
  if (!std::isfinite(overall)) return e;
  double low = e.depth_mm, high = e.depth_mm;
  for (std::size_t k = 0; k < depths.size(); ++k) {
    if (best_chi2[k] <= overall + 1) {
      low = std::min(low, depths[k]);
      high = std::max(high, depths[k]);
    }
  }
  e.valid = true;
  e.chi2 = overall;
  e.wide_enough = !(equivalent_diameter_mm > 0) || equivalent_diameter_mm >= kMinDiameterToDepth * e.depth_mm;
  e.constrained = e.constrained && e.wide_enough;
  e.uncertainty_mm = std::max(kStep, (high - low) / 2);
  return e;
}

double constant_flux_rise_k(double flux_w_m2, double effusivity_si, double seconds) {
  return seconds <= 0 ? 0 : 2 * flux_w_m2 / effusivity_si * std::sqrt(seconds / std::numbers::pi);
}

}  // namespace thermocell
