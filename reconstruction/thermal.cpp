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

}  // namespace thermocell
