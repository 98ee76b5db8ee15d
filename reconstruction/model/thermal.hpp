#pragma once

#include <complex>
#include <span>
#include <string_view>
#include <vector>

namespace thermocell {

// Thermal diffusion length mu = sqrt(alpha / (pi f)) of a periodic heat wave
// (Busse 1979; ARCHITECTURE.md "Thermal penetration depth"). Amplitude images see
// to about mu, phase images to about 2 mu.
double thermal_diffusion_length_mm(double diffusivity_mm2_s, double frequency_hz);
// A part of unknown thickness (0) is taken as thick: ten diffusion lengths of the
// lowest frequency, where no wave reaches its back face.
double thickness_or_thick_mm(double thickness_mm, double diffusivity_mm2_s, double lowest_frequency_hz);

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

// One layer of a laminate for the thermal quadrupole method (Maillet, Andre,
// Batsale, Degiovanni, Moyne: Thermal Quadrupoles, Wiley 2000, ch. 1 and 3): a
// slab of its thickness, conductivity and diffusivity, or, with thickness 0, a
// contact resistance (an unbonded interface).
struct ThermalLayer {
  double thickness_mm = 0;
  double conductivity_w_mk = 0;
  double diffusivity_mm2_s = 0;
  double resistance_m2k_w = 0;  // of a contact layer (thickness 0)
};

// Surface temperature phasor of a stack of layers, the first heated by a periodic
// flux of 1 W/m^2 at frequency f, the last with an adiabatic back face, in the
// convention of thermal_wave_surface_response (1 / (k sigma) for a thick slab).
// Each slab's quadrupole [[ch, sh / (k q)], [k q sh, ch]] (q = sqrt(i omega / alpha))
// is applied as an impedance from the back up, Z = (Z' + th / (k q)) / (k q th Z' + 1),
// which stays finite for slabs many diffusion lengths thick.
std::complex<double> layered_surface_response(std::span<const ThermalLayer> layers, double frequency_hz);

// Reference inserts as planted in NDT reference panels, from handbook values:
// conductivity and diffusivity of the film, its usual thickness, and the contact
// resistance of its two unbonded faces (a film does not bond to the resin; about
// 1e-4 m^2 K / W a face, an air film of 2.6 um).
struct InsertKind {
  std::string_view name;
  double conductivity_w_mk = 0;
  double diffusivity_mm2_s = 0;
  double thickness_mm = 0;
  double contact_resistance_m2k_w = 0;  // both faces together
};
std::span<const InsertKind> reference_inserts();  // air_gap, ptfe_film, release_film, aluminium_foil
const InsertKind* find_insert(std::string_view name);

// The laminate without and with an insert at `depth_mm` (to its top face) of
// `thickness_mm` (0: the kind's usual).
struct Laminate {
  double thickness_mm = 0;
  double conductivity_w_mk = 0;
  double diffusivity_mm2_s = 0;
};
std::vector<ThermalLayer> sound_stack(const Laminate& laminate);
std::vector<ThermalLayer> insert_stack(const Laminate& laminate, const InsertKind& insert, double depth_mm,
                                       double thickness_mm = 0);

// Phase contrast of a wide insert (the 1D limit) at frequency f, rad: arg of the
// flawed surface response minus arg of the sound one. The lock-in phase lag is
// -arg, so this is minus the phase-image contrast in ARCHITECTURE.md's sign.
double insert_phase_contrast_rad(const Laminate& laminate, const InsertKind& insert, double depth_mm,
                                 double frequency_hz);

// The deepest depth at which a wide insert of this kind still shows a phase
// contrast of at least its frequency's threshold at one of the frequencies
// (`thresholds_rad[i]` for `frequencies_hz[i]`): searched from the surface in
// 0.05 mm steps to the back wall (0: not even at the surface).
double detectable_depth_mm(const Laminate& laminate, const InsertKind& insert, std::span<const double> frequencies_hz,
                           std::span<const double> thresholds_rad);

// The depths at which such an insert shows, as ranges of the same 0.05 mm steps,
// shallowest first; a range that starts at the first step starts at 0 (the
// surface). The contrast of a film whose effusivity differs little from the
// laminate's changes sign with depth at each frequency, so a plan's frequencies can
// leave a band of depths where it shows at none (at the demo's: a release film at
// 0.5 mm). The last range ends at detectable_depth_mm.
struct DepthRange {
  double from_mm = 0;
  double to_mm = 0;
};
std::vector<DepthRange> detectable_depth_ranges_mm(const Laminate& laminate, const InsertKind& insert,
                                                   std::span<const double> frequencies_hz,
                                                   std::span<const double> thresholds_rad);
// The claim holds for an insert whose diameter is at least this many depths (or
// diffusion lengths, whichever is longer): its centre's contrast is then within 2 %
// of the 1D limit (tests/unit/lateral_heat_flow_test.cpp). A narrower one shows less.
inline constexpr double kWideInsertDiameterToDepth = 8;

// Lateral heat flow at the centre of a finite defect. The 1D model is the limit of
// a defect much wider than its depth: around a narrower one heat flows past the
// edge, and its contrast falls and shifts, more at low frequencies. To first order
// in the defect (a thin layer at depth d adds a temperature jump over its footprint
// S), each in-plane Fourier component kappa of the jump reaches the front face of
// the slab (front heated, back adiabatic) through
//   g(kappa) = [sinh(s (L - d)) / sinh(s L)] / [sinh(q (L - d)) / sinh(q L)],
//   s^2 = kappa^2 + q^2, q^2 = i 2 pi f / alpha,
// the Fourier-transformed quadrupoles of the slab above and below the jump
// (Maillet, Andre, Batsale, Degiovanni, Moyne: Thermal Quadrupoles, Wiley 2000,
// ch. 3). The contrast at the footprint's centre is then F times the 1D one, F the
// inverse transform of g S^ at the centre. For a disc of diameter D in a laminate
// whose diffusivity along the fibres is A times the through-thickness one (across
// the fibres: the same), the coordinate along the fibres scaled by 1 / sqrt(A)
// makes the disc an ellipse of semi-axes D / (2 sqrt(A)) and D / 2 in an isotropic
// slab, and
//   F = integral over kappa of W(kappa) g(kappa),
//   W(kappa) = 1 / (2 pi) integral over theta of rho(theta) J1(kappa rho(theta)),
// rho the ellipse's radius in direction theta (each direction's Hankel transform of
// a disc). F is 1 at a wide defect's centre. The integral runs to 6 / b, b a
// fiftieth of the radius: the disc's edge blurred by b, which leaves its centre
// alone and keeps the count of terms the same at every size.
class LateralCentreFactor {
 public:
  LateralCentreFactor(double diameter_mm, double in_plane_anisotropy);
  std::complex<double> at(const Laminate& laminate, double depth_mm, double frequency_hz) const;

 private:
  double step_per_mm_ = 0;
  std::vector<double> weights_;  // W(kappa_i) with the Simpson weight and the step
};

// What the inversion knows of a defect's footprint: the diameter of the contour at
// half its core contrast (0: not known, the wide 1D limit), and the laminate's
// in-plane anisotropy (along the fibres over through the thickness).
struct DefectFootprint {
  double outline_diameter_mm = 0;
  double in_plane_anisotropy = 1;
};

// A defect's depth from its phase contrast at several frequencies (phase-image
// sign, lag: minus insert_phase_contrast_rad) and each one's noise sigma: the
// depth, reference insert kind and diameter whose contrasts at the defect's centre
// fit best in least squares, depths searched in 0.02 mm steps. The diameter is a
// nuisance parameter between half the outline's diameter and the outline's: around
// a narrow defect the contour at half the core contrast lies outside its edge (the
// centre's contrast falls, and the camera's and the mesh's sampling blur it
// further), on a wide one at its edge. The uncertainty is the half-width of the
// depths whose best fit over kinds and diameters lies within chi^2_min + 1 (one
// sigma of one parameter), never below the step. `constrained`: the contrast
// reaches 5 sigma at two frequencies or more, what a depth needs to be more than a
// guess, and the defect is wide enough for the lateral model (below).
//
// The lateral model is first order in the defect. Against a finite-volume solution
// of the full axisymmetric heat equation with a contact resistance on a disc
// (tests/unit/lateral_heat_flow_test.cpp), discs of PTFE's and air's resistance 4
// to 6 depths across: its centre contrast is within 11 % at 0.4 and 0.1 Hz, and at
// 0.05 Hz (a diffusion length longer than the depth) 12-25 % high where the 1D
// model's is 35-94 % high; the depths inverted from those solutions were 0.02-0.18
// mm off. Below 4 depths the heat that goes round the defect is more than first
// order. In an isotropic laminate the 1D model's depths of those discs were as
// close; the edge matters most where the heat runs along the fibres (the demo's
// narrow air gap, 5 mm at 1.2 mm, fibres 4 times faster: 1.72 mm by the 1D model).
// A defect is wide enough when its outline's diameter (which the blur widens) is
// at least kMinDiameterToDepth times the depth found; no outline: the 1D limit,
// not checked.
inline constexpr double kMinDiameterToDepth = 4;
struct DepthEstimate {
  bool valid = false;
  double depth_mm = 0;
  double uncertainty_mm = 0;
  std::string_view kind;
  double diameter_mm = 0;  // fitted; 0 without an outline
  int frequencies_above_5_sigma = 0;
  bool wide_enough = true;
  bool constrained = false;
  double chi2 = 0;
};
DepthEstimate invert_depth(const Laminate& laminate, std::span<const double> frequencies_hz,
                           std::span<const double> contrasts_rad, std::span<const double> sigmas_rad,
                           const DefectFootprint& footprint = {});

// Temperature rise of a semi-infinite body's surface under a constant flux q for
// t seconds: 2 q / e * sqrt(t / pi). The slow warm-up under the lamps' mean power.
double constant_flux_rise_k(double flux_w_m2, double effusivity_si, double seconds);

}  // namespace thermocell
