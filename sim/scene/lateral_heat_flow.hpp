#pragma once

#include <complex>
#include <vector>

#include "reconstruction/model/thermal.hpp"

// Lateral heat flow around a buried defect of finite size, for the scene renderer.
//
// The one-dimensional quadrupole model (reconstruction/model/thermal.hpp) is the limit of
// a defect much wider than its depth and the diffusion length. Around a finite one
// the heat flows past its edge, and its surface contrast falls as its size-to-depth
// ratio falls, more at low frequencies (the diffusion length grows). The renderer
// takes the 1D contrast of the defect's layer stack and shapes it laterally with
// the three-dimensional thermal-wave solution of the same laminate to first order
// in the defect (the Born approximation):
//
// A thin layer at depth d, of resistance R over a footprint S(x, y), under uniform
// periodic heating, adds a temperature jump R q_d S(x, y) at depth d, q_d the flux
// there. In-plane Fourier components (kappa_a, kappa_c) of that jump reach the
// front face of a slab of thickness L (front heated, back adiabatic) through
//   G(kappa) = sinh(s (L - d)) / sinh(s L),  s^2 = A kappa_a^2 + kappa_c^2 + i w / alpha,
// from the thermal quadrupoles of the slab above and below the jump (Maillet et
// al., Thermal Quadrupoles, Wiley 2000, ch. 3, the Fourier-Laplace transformed
// quadrupole of a layer, with the in-plane wave numbers in s). A is the diffusivity
// along the fibres over that across them; across the fibres the diffusivity is
// taken as the through-thickness one (a unidirectional ply's transverse isotropy).
// G(0) is the 1D limit, so the lateral factor
//   F(x, y) = IFFT[ G(kappa) / G(0) * FFT[S] ]
// is 1 inside a wide defect, 1/2 on a straight edge, and smaller and phase-shifted
// over a small or deep one. The rendered response is sound + F (flawed_1D - sound).
//
// How it was checked (tests/unit/lateral_heat_flow_test.cpp): against an
// independent finite-volume solution of the axisymmetric frequency-domain heat
// equation with a real contact resistance on a disc (not linearised), and against
// the 1D model for wide discs. Not modelled: the insert's own lateral conduction
// (an aluminium foil spreads heat along itself) and the defect's interaction with
// its neighbours (each pixel takes the nearest defect).
namespace thermocell::sim {

struct LateralFootprint {
  double half_size_mm = 0;  // radius of a circle, half the side of a square
  bool square = false;
  double depth_mm = 0;
};

// Signed distance of (along, across) to the footprint's edge, negative inside.
double edge_distance_mm(const LateralFootprint& footprint, double along_mm, double across_mm);

// G(kappa) / G(0) above: the front-face transfer of a temperature jump at `depth_mm`
// for the in-plane wave number squared (anisotropy applied), relative to the 1D limit.
std::complex<double> buried_jump_transfer(double thickness_mm, double diffusivity_mm2_s, double depth_mm,
                                          double kappa2_per_mm2, double frequency_hz);

// F of one defect at one frequency, on a grid in the defect's tangent frame
// (along the fibres, across them), centred on the defect.
class LateralContrastMap {
 public:
  LateralContrastMap(const Laminate& laminate, double in_plane_anisotropy, const LateralFootprint& footprint,
                     double frequency_hz);

  // Bilinear in the grid; 0 beyond it (where the defect's heat no longer reaches).
  std::complex<double> at(double along_mm, double across_mm) const;

  // How far from its centre a defect's heat reaches at any frequency: the
  // renderer keeps a pixel's defect within it.
  static double geometric_reach_mm(const Laminate& laminate, double in_plane_anisotropy,
                                   const LateralFootprint& footprint);

 private:
  double spacing_mm_ = 0.25;
  int n_along_ = 0, n_across_ = 0;
  std::vector<std::complex<float>> values_;  // row-major, across rows
};

}  // namespace thermocell::sim
