#include "reconstruction/thermal.hpp"

#include <cmath>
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

double constant_flux_rise_k(double flux_w_m2, double effusivity_si, double seconds) {
  return seconds <= 0 ? 0 : 2 * flux_w_m2 / effusivity_si * std::sqrt(seconds / std::numbers::pi);
}

}  // namespace thermocell
