#pragma once

#include <complex>

namespace thermocell {

// Thermal diffusion length mu = sqrt(alpha / (pi f)) of a periodic heat wave
// (Busse 1979; ARCHITECTURE.md "Thermal penetration depth"). Amplitude images see
// to about mu, phase images to about 2 mu.
double thermal_diffusion_length_mm(double diffusivity_mm2_s, double frequency_hz);

// Depth to which the lock-in phase still shows a defect: about 2 mu.
double phase_depth_mm(double diffusivity_mm2_s, double frequency_hz);

// Thermal effusivity e = k / sqrt(alpha), W s^0.5 / (m^2 K).
double effusivity(double conductivity_w_mk, double diffusivity_mm2_s);

// Reflection coefficient of a thermal wave at the interface from material 1 into
// material 2: (e1 - e2) / (e1 + e2). +1 at an insulating gap, -1 at a perfect conductor.
double thermal_reflection(double effusivity_1, double effusivity_2);

// Surface temperature phasor of a slab heated by a periodic flux of 1 W/m^2 at
// frequency f, with one interface at `depth_mm` reflecting with `reflection`
// (one-dimensional thermal-wave theory, complex wave number sigma = (1 + i) / mu):
//   T = 1 / (k sigma) * (1 + R exp(-2 sigma d)) / (1 - R exp(-2 sigma d))
// in kelvin. Re{T exp(i 2 pi f t)} is the surface temperature for the flux
// cos(2 pi f t); the lock-in phase lag of ARCHITECTURE.md is -arg(T), 45 degrees for
// a semi-infinite body.
std::complex<double> thermal_wave_surface_response(double conductivity_w_mk, double diffusivity_mm2_s,
                                                   double frequency_hz, double depth_mm, double reflection);

// Temperature rise of a semi-infinite body's surface under a constant flux q for
// t seconds: 2 q / e * sqrt(t / pi). The slow warm-up under the lamps' mean power.
double constant_flux_rise_k(double flux_w_m2, double effusivity_si, double seconds);

}  // namespace thermocell
