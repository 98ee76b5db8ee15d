#include <catch2/catch.hpp>

#include <cmath>
#include <complex>
#include <numbers>

#include "reconstruction/thermal.hpp"

TEST_CASE("Thermal diffusion length reproduces the seed thesis' depths", "[thermal]") {
  // ARCHITECTURE.md: CFRP, alpha = 0.4 mm^2/s: 0.4 Hz -> 0.56 mm, 0.1 Hz -> 1.12 mm, 0.05 Hz -> 1.59 mm.
  CHECK(thermocell::thermal_diffusion_length_mm(0.4, 0.4) == Approx(0.56).margin(0.005));
  CHECK(thermocell::thermal_diffusion_length_mm(0.4, 0.1) == Approx(1.12).margin(0.01));
  CHECK(thermocell::thermal_diffusion_length_mm(0.4, 0.05) == Approx(1.59).margin(0.01));
  // Quartering the frequency doubles the depth: mu ~ f^-1/2.
  CHECK(thermocell::thermal_diffusion_length_mm(0.4, 0.025) ==
        Approx(2 * thermocell::thermal_diffusion_length_mm(0.4, 0.1)).epsilon(1e-12));
  CHECK(thermocell::phase_depth_mm(0.4, 0.05) == Approx(3.19).margin(0.01));
}

TEST_CASE("Thermal-wave response: semi-infinite limit, deeper defects fainter, phase contrast gone beyond 2 mu", "[thermal]") {
  using namespace thermocell;
  const double k = 0.6, alpha = 0.4, f = 0.1;  // CFRP of the demo scene, mu = 1.13 mm
  const double mu = thermal_diffusion_length_mm(alpha, f);
  // No interface (or one very deep): |T| = mu / (k sqrt 2) per W/m^2, lagging 45 degrees.
  const auto deep = thermal_wave_surface_response(k, alpha, f, 50, 1.0);
  CHECK(std::abs(deep) == Approx(mu * 1e-3 / (k * std::sqrt(2.0))).epsilon(1e-9));
  CHECK(-std::arg(deep) == Approx(std::numbers::pi / 4).epsilon(1e-9));
  // Air behind CFRP reflects almost fully; aluminium reverses the sign.
  const double e_cfrp = effusivity(k, alpha), e_air = effusivity(0.026, 22), e_al = effusivity(237, 97);
  CHECK(thermal_reflection(e_cfrp, e_air) > 0.98);
  CHECK(thermal_reflection(e_cfrp, e_al) < -0.9);
  // An air gap: the phase contrast to sound material falls with depth over the first
  // diffusion length, passes the blind depth near 1.6 mu, has a weak second lobe near
  // 2 mu (under 2 degrees) and is below 0.1 degree from 3 mu on.
  const double r = thermal_reflection(e_cfrp, e_air);
  const auto phase_contrast_deg = [&](double d) {
    return std::abs(std::arg(thermal_wave_surface_response(k, alpha, f, d, r)) - std::arg(deep)) * 180 / std::numbers::pi;
  };
  CHECK(phase_contrast_deg(0.25 * mu) > phase_contrast_deg(0.5 * mu));
  CHECK(phase_contrast_deg(0.5 * mu) > phase_contrast_deg(mu));
  CHECK(phase_contrast_deg(mu) > 10);
  for (double d = 2 * mu; d < 4 * mu; d += 0.05 * mu) CHECK(phase_contrast_deg(d) < 2);
  for (double d = 3 * mu; d < 6 * mu; d += 0.05 * mu) CHECK(phase_contrast_deg(d) < 0.1);
  // Warm-up: 750 W/m^2 for 100 s on CFRP is several kelvin, growing with sqrt(t).
  const double rise = constant_flux_rise_k(750, e_cfrp, 100);
  CHECK(rise == Approx(2 * 750 / e_cfrp * std::sqrt(100 / std::numbers::pi)));
  CHECK(constant_flux_rise_k(750, e_cfrp, 400) == Approx(2 * rise));
}
