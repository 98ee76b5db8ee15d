#pragma once

namespace thermocell {

// Thermal diffusion length mu = sqrt(alpha / (pi f)) of a periodic heat wave
// (Busse 1979; ARCHITECTURE.md "Thermal penetration depth"). Amplitude images see
// to about mu, phase images to about 2 mu.
double thermal_diffusion_length_mm(double diffusivity_mm2_s, double frequency_hz);

// Depth to which the lock-in phase still shows a defect: about 2 mu.
double phase_depth_mm(double diffusivity_mm2_s, double frequency_hz);

}  // namespace thermocell
