#include <catch2/catch.hpp>

#include <cmath>
#include <complex>
#include <numbers>
#include <vector>
#include <algorithm>

#include "reconstruction/model/thermal.hpp"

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

// The layered model against closed forms it does not share code with: the
// reflection formula (an interface between two half-spaces), the adiabatic slab
// 1 / (k sigma tanh(sigma L)), and the series rule for a resistance at the surface.
TEST_CASE("Layered thermal waves: the quadrupole stack reproduces the closed forms", "[thermal]") {
  using namespace thermocell;
  const double k = 0.6, alpha = 0.4, f = 0.1;
  const double mu_m = thermal_diffusion_length_mm(alpha, f) * 1e-3;
  const std::complex<double> sigma(1 / mu_m, 1 / mu_m);

  // An adiabatic slab of 2 mm.
  const std::vector<ThermalLayer> slab{{2, k, alpha, 0}};
  const std::complex<double> expected_slab = 1.0 / (k * sigma * std::tanh(sigma * 2e-3));
  CHECK(std::abs(layered_surface_response(slab, f) - expected_slab) < 1e-9 * std::abs(expected_slab));

  // 0.8 mm of CFRP on a very thick layer of aluminium: the two-medium reflection.
  const std::vector<ThermalLayer> on_aluminium{{0.8, k, alpha, 0}, {500, 237, 97, 0}};
  const double r = thermal_reflection(effusivity(k, alpha), effusivity(237, 97));
  const auto expected_al = thermal_wave_surface_response(k, alpha, f, 0.8, r);
  CHECK(std::abs(layered_surface_response(on_aluminium, f) - expected_al) < 1e-6 * std::abs(expected_al));

  // A resistance on top adds in series.
  const std::vector<ThermalLayer> resisted{{0, 0, 0, 3e-4}, {2, k, alpha, 0}};
  CHECK(std::abs(layered_surface_response(resisted, f) - (expected_slab + 3e-4)) < 1e-9 * std::abs(expected_slab));

  // A film of the laminate's own material and no contact resistance is no defect.
  const InsertKind same{"same", k, alpha, 0.1, 0};
  const Laminate laminate{4, k, alpha};
  CHECK(std::abs(insert_phase_contrast_rad(laminate, same, 1.0, f)) < 1e-9);
}

TEST_CASE("Layered thermal waves: inserts fainter with depth and thinner films, the claim follows the threshold", "[thermal]") {
  using namespace thermocell;
  const Laminate laminate{4, 0.6, 0.4};
  const InsertKind& air = *find_insert("air_gap");
  const InsertKind& ptfe = *find_insert("ptfe_film");
  REQUIRE(find_insert("release_film") != nullptr);
  REQUIRE(find_insert("aluminium_foil") != nullptr);
  CHECK(find_insert("steel") == nullptr);
  // At 0.4 Hz (mu 0.56 mm) an air gap at 0.3 mm shows far more than a PTFE film there,
  // and both fade by 1.5 mm.
  const double air_shallow = std::abs(insert_phase_contrast_rad(laminate, air, 0.3, 0.4));
  const double ptfe_shallow = std::abs(insert_phase_contrast_rad(laminate, ptfe, 0.3, 0.4));
  CHECK(air_shallow > 0.1);
  CHECK(ptfe_shallow > 0.01);
  CHECK(air_shallow > 3 * ptfe_shallow);
  CHECK(std::abs(insert_phase_contrast_rad(laminate, air, 1.5, 0.4)) < 0.01);
  // A thicker film of the same kind shows more.
  const InsertKind thick_ptfe{"ptfe", ptfe.conductivity_w_mk, ptfe.diffusivity_mm2_s, 0.3, ptfe.contact_resistance_m2k_w};
  CHECK(std::abs(insert_phase_contrast_rad(laminate, thick_ptfe, 0.6, 0.1)) >
        std::abs(insert_phase_contrast_rad(laminate, ptfe, 0.6, 0.1)));

  // The claim: deeper with lower frequencies, shallower with a higher threshold, and
  // at the claimed depth the contrast is at least the threshold while 0.1 mm deeper
  // it is not at any frequency.
  const std::vector<double> demo{0.4, 0.1, 0.05}, fast{0.4};
  const std::vector<double> low(3, 0.005), high(3, 0.02);
  const double air_demo = detectable_depth_mm(laminate, air, demo, low);
  CHECK(air_demo > detectable_depth_mm(laminate, air, fast, low));
  CHECK(detectable_depth_mm(laminate, air, demo, high) < air_demo);
  CHECK(detectable_depth_mm(laminate, ptfe, demo, low) < air_demo);
  // A noisy lowest frequency takes its depth away.
  CHECK(detectable_depth_mm(laminate, air, demo, std::vector<double>{0.005, 0.005, 0.5}) < air_demo);
  double best_at = 0, best_deeper = 0;
  for (double f : demo) {
    best_at = std::max(best_at, std::abs(insert_phase_contrast_rad(laminate, air, air_demo, f)));
    best_deeper = std::max(best_deeper, std::abs(insert_phase_contrast_rad(laminate, air, air_demo + 0.1, f)));
  }
  CHECK(best_at >= 0.005);
  CHECK(best_deeper < 0.005);
  // Beyond about 2 mu of the lowest frequency (3.19 mm) nothing shows.
  CHECK(air_demo < 3.2);
  CHECK(air_demo > 2.0);

  // At the demo's thresholds a release film, whose contrast changes sign with depth
  // at each frequency, shows at none around 0.5 mm: two ranges, the blind band
  // between them, and at each range's ends the contrast reaches a threshold.
  const std::vector<double> measured{0.058, 0.0216, 0.0153};
  const auto shows = [&](const InsertKind& kind, double depth) {
    for (std::size_t i = 0; i < demo.size(); ++i) {
      if (std::abs(insert_phase_contrast_rad(laminate, kind, depth, demo[i])) >= measured[i]) return true;
    }
    return false;
  };
  const InsertKind& release = *find_insert("release_film");
  const std::vector<DepthRange> film = detectable_depth_ranges_mm(laminate, release, demo, measured);
  REQUIRE(film.size() == 2);
  CHECK(film[0].from_mm == 0);
  CHECK(film[0].to_mm < 0.5);
  CHECK(film[1].from_mm > 0.5);
  CHECK(film[1].to_mm == Approx(detectable_depth_mm(laminate, release, demo, measured)));
  CHECK_FALSE(shows(release, 0.5));
  for (const DepthRange& r : film) {
    CHECK(shows(release, std::max(r.from_mm, 0.05)));
    CHECK(shows(release, r.to_mm));
  }
  CHECK(shows(release, film[0].to_mm + 0.05) == false);
  const std::vector<DepthRange> gap = detectable_depth_ranges_mm(laminate, air, demo, measured);
  REQUIRE(gap.size() == 1);
  CHECK(gap[0].from_mm == 0);
}

TEST_CASE("Depth inversion: contrasts of the model with noise give back the depth, kind and an honest uncertainty", "[thermal]") {
  using namespace thermocell;
  const Laminate laminate{4, 0.6, 0.4};
  const std::vector<double> frequencies{0.4, 0.1, 0.05};
  const std::vector<double> sigmas(3, 0.002);
  // Phase-image sign: minus the response's arg contrast. A fixed "noise" of
  // +1.5 sigma, -1 sigma, +0.5 sigma.
  const std::vector<double> noise{0.003, -0.002, 0.001};
  for (const auto& [kind, depth] : {std::pair{"air_gap", 0.6}, std::pair{"air_gap", 1.5}, std::pair{"ptfe_film", 0.8}}) {
    INFO(kind << " at " << depth << " mm");
    std::vector<double> contrasts;
    for (std::size_t i = 0; i < 3; ++i) {
      contrasts.push_back(-insert_phase_contrast_rad(laminate, *find_insert(kind), depth, frequencies[i]) + noise[i]);
    }
    const DepthEstimate e = invert_depth(laminate, frequencies, contrasts, sigmas);
    REQUIRE(e.valid);
    CHECK(e.constrained);
    CHECK(std::abs(e.depth_mm - depth) <= std::max(0.25 * depth, 0.3));
    CHECK(std::abs(e.depth_mm - depth) <= 3 * e.uncertainty_mm);
    CHECK(e.uncertainty_mm >= 0.02);
  }
  // The same contrasts from a defect whose outline is narrower than 4 depths:
  // outside the lateral model's domain, not constrained however strong; from a wide
  // one, constrained, and the fitted diameter lies within the outline's half and
  // whole.
  std::vector<double> strong;
  for (std::size_t i = 0; i < 3; ++i) strong.push_back(-insert_phase_contrast_rad(laminate, *find_insert("air_gap"), 1.0, frequencies[i]));
  const DepthEstimate narrow = invert_depth(laminate, frequencies, strong, sigmas, {1.5, 1});
  CHECK(narrow.valid);
  CHECK_FALSE(narrow.wide_enough);
  CHECK_FALSE(narrow.constrained);
  CHECK(narrow.frequencies_above_5_sigma >= 2);
  const DepthEstimate wide = invert_depth(laminate, frequencies, strong, sigmas, {40, 4});
  CHECK(wide.wide_enough);
  CHECK(wide.constrained);
  CHECK(wide.depth_mm == Approx(1.0).margin(0.03));
  CHECK(wide.diameter_mm >= 20 - 1e-9);
  CHECK(wide.diameter_mm <= 40 + 1e-9);
  // Nothing above 5 sigma: a guess, said so.
  const DepthEstimate faint = invert_depth(laminate, frequencies, std::vector<double>{0.004, -0.003, 0.002}, sigmas);
  CHECK_FALSE(faint.constrained);
  CHECK(faint.frequencies_above_5_sigma == 0);
  // No usable layer: no estimate.
  const double nan = std::nan("");
  CHECK_FALSE(invert_depth(laminate, frequencies, std::vector<double>{nan, nan, nan}, sigmas).valid);
}
