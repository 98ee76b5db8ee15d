#include <catch2/catch.hpp>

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
