// The scene's lateral heat flow (sim/scene/lateral_heat_flow.hpp) against physics
// it does not share: a finite-volume solution of the axisymmetric heat equation in
// the frequency domain, a slab heated on its front face with a contact resistance
// on a disc at some depth, solved as is (not linearised in the resistance). The
// renderer's response at the disc's centre is sound + F (flawed_1D - sound); the
// solution's is its own. Both give the phase contrast an examiner measures.
#include <catch2/catch.hpp>

#include <Eigen/SparseCore>
#include <Eigen/SparseLU>

#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>
#include <vector>

#include "reconstruction/model/thermal.hpp"
#include "sim/scene/lateral_heat_flow.hpp"

using namespace thermocell;

namespace {

struct Disc {
  double radius_mm = 0;
  double depth_mm = 0;
  double resistance_m2k_w = 0;
};

// The front-face temperature phasor at r = 0 for a flux of 1 W/m^2 (K), the
// convention of layered_surface_response. Cells of hr x hz in (r, z); the disc's
// resistance sits on the cell face at its depth; the back face and the outer
// radius are adiabatic. Each cell: sum over faces of (conductance / k)(T' - T)
// = (i w / alpha) V T, less the front flux on the top row.
std::complex<double> finite_volume_centre(const Laminate& l, const Disc& disc, double frequency_hz, double hr_mm,
                                          double hz_mm, double outer_mm) {
  const int nr = static_cast<int>(std::round(outer_mm / hr_mm));
  const int nz = static_cast<int>(std::round(l.thickness_mm / hz_mm));
  const int jd = static_cast<int>(std::round(disc.depth_mm / hz_mm));  // the face above row jd
  const std::complex<double> iw_over_alpha(0, 2 * std::numbers::pi * frequency_hz / l.diffusivity_mm2_s);
  const double kr_mm = l.conductivity_w_mk * disc.resistance_m2k_w * 1e3;
  const double flux_over_k = 1e-3 / l.conductivity_w_mk;  // K/mm for 1 W/m^2
  const auto index = [nr](int i, int j) { return j * nr + i; };
  std::vector<Eigen::Triplet<std::complex<double>>> a;
  Eigen::VectorXcd b = Eigen::VectorXcd::Zero(static_cast<Eigen::Index>(nr) * nz);
  for (int j = 0; j < nz; ++j) {
    for (int i = 0; i < nr; ++i) {
      const double r = (i + 0.5) * hr_mm;
      std::complex<double> diagonal = -iw_over_alpha * r * hr_mm * hz_mm;
      const auto link = [&](int i2, int j2, double c) {
        a.emplace_back(index(i, j), index(i2, j2), c);
        diagonal -= c;
      };
      if (i > 0) link(i - 1, j, i * hz_mm);
      if (i + 1 < nr) link(i + 1, j, (i + 1) * hz_mm);
      const double area = r * hr_mm;
      const bool on_disc = r < disc.radius_mm;
      if (j > 0) link(i, j - 1, area / (hz_mm + (j == jd && on_disc ? kr_mm : 0)));
      if (j + 1 < nz) link(i, j + 1, area / (hz_mm + (j + 1 == jd && on_disc ? kr_mm : 0)));
      if (j == 0) b(index(i, j)) = -flux_over_k * area;
      a.emplace_back(index(i, j), index(i, j), diagonal);
    }
  }
  Eigen::SparseMatrix<std::complex<double>> m(b.size(), b.size());
  m.setFromTriplets(a.begin(), a.end());
  Eigen::SparseLU<Eigen::SparseMatrix<std::complex<double>>> lu;
  lu.compute(m);
  REQUIRE(lu.info() == Eigen::Success);
  const Eigen::VectorXcd t = lu.solve(b);
  // From the top cell's centre to the face: the known flux over half a cell.
  return t(index(0, 0)) + flux_over_k * hz_mm / 2;
}

std::vector<ThermalLayer> resistance_stack(const Laminate& l, double depth_mm, double resistance) {
  return {{depth_mm, l.conductivity_w_mk, l.diffusivity_mm2_s, 0},
          {0, 0, 0, resistance},
          {l.thickness_mm - depth_mm, l.conductivity_w_mk, l.diffusivity_mm2_s, 0}};
}

// The renderer's phase contrast at the disc's centre (rad).
double rendered_centre_contrast(const Laminate& l, const Disc& disc, double frequency_hz) {
  const std::complex<double> sound = layered_surface_response(sound_stack(l), frequency_hz);
  const std::complex<double> flawed =
      layered_surface_response(resistance_stack(l, disc.depth_mm, disc.resistance_m2k_w), frequency_hz);
  const sim::LateralContrastMap map(l, 1, {disc.radius_mm, false, disc.depth_mm}, frequency_hz);
  return std::arg((sound + map.at(0, 0) * (flawed - sound)) / sound);
}

double one_d_contrast(const Laminate& l, const Disc& disc, double frequency_hz) {
  return std::arg(layered_surface_response(resistance_stack(l, disc.depth_mm, disc.resistance_m2k_w), frequency_hz) /
                  layered_surface_response(sound_stack(l), frequency_hz));
}

const Laminate kLaminate{4, 0.6, 0.4};  // the demo's CFRP

}  // namespace

TEST_CASE("Lateral heat flow: the finite-volume solution meets the 1D model under a wide disc", "[scene][lateral]") {
  // The check of the check: a disc 80 mm across at 1 mm is the 1D limit.
  const Disc disc{40, 1.0, 1.9e-3};
  const double f = 0.1;
  const std::complex<double> sound_fv = finite_volume_centre(kLaminate, {0, 1.0, 0}, f, 0.5, 0.02, 60);
  const std::complex<double> flawed_fv = finite_volume_centre(kLaminate, disc, f, 0.5, 0.02, 60);
  const std::complex<double> sound = layered_surface_response(sound_stack(kLaminate), f);
  CHECK(std::abs(sound_fv / sound - 1.0) < 0.01);
  const double fv = std::arg(flawed_fv / sound_fv), model = one_d_contrast(kLaminate, disc, f);
  INFO("finite volume " << fv << " rad, 1D " << model << " rad");
  CHECK(std::abs(fv - model) < 0.02 * std::abs(model));
}

TEST_CASE("Lateral heat flow: a finite disc's centre contrast as the finite-volume solution gives it", "[scene][lateral]") {
  struct Case {
    Disc disc;
    double frequency_hz;
  };
  // Discs whose diameter-to-depth ratio runs from 12 down to 4, a film's
  // resistance (PTFE 0.1 mm with its faces, 6e-4 m^2 K/W) and an air gap's
  // (0.05 mm, 1.9e-3), at the demo plan's frequencies.
  const std::vector<Case> cases{
      {{6, 1.0, 6e-4}, 0.1},   {{6, 1.0, 1.9e-3}, 0.1}, {{3, 1.5, 6e-4}, 0.05},
      {{5, 2.0, 1.9e-3}, 0.05}, {{10, 2.0, 6e-4}, 0.05}, {{2, 1.0, 1.9e-3}, 0.1},
  };
  constexpr double kHr = 0.08, kHz = 0.025, kOuter = 24;
  std::vector<std::pair<double, std::complex<double>>> sound_fv;  // per frequency: R = 0 is the same slab at every depth
  for (const Case& c : cases) {
    INFO("disc of radius " << c.disc.radius_mm << " mm at " << c.disc.depth_mm << " mm, " << c.disc.resistance_m2k_w
                           << " m^2 K/W, " << c.frequency_hz << " Hz");
    auto sound = std::find_if(sound_fv.begin(), sound_fv.end(), [&](const auto& s) { return s.first == c.frequency_hz; });
    if (sound == sound_fv.end()) {
      sound_fv.emplace_back(c.frequency_hz, finite_volume_centre(kLaminate, {0, 1, 0}, c.frequency_hz, kHr, kHz, kOuter));
      sound = sound_fv.end() - 1;
    }
    const double fv = std::arg(finite_volume_centre(kLaminate, c.disc, c.frequency_hz, kHr, kHz, kOuter) / sound->second);
    const double rendered = rendered_centre_contrast(kLaminate, c.disc, c.frequency_hz);
    const double wide = one_d_contrast(kLaminate, c.disc, c.frequency_hz);
    INFO("phase contrast: finite volume " << fv << " rad, rendered " << rendered << " rad, 1D " << wide << " rad");
    if (c.disc.radius_mm * 2 / c.disc.depth_mm >= 4 && c.disc.resistance_m2k_w < 1e-3 ||
        c.disc.radius_mm * 2 / c.disc.depth_mm >= 5) {
      // Measured: within 0.1-5 % (the first-order solution is exact as the
      // resistance goes to 0, and the wider the disc the less the edge matters).
      CHECK(std::abs(rendered - fv) <= 0.06 * std::abs(fv));
    } else {
      // An air gap 4 mm across at 1 mm: the heat that goes round a strong
      // resistance is more than first order; the rendered contrast is 15 % above
      // the solution's, half of the 1D model's 29 %.
      CHECK(std::abs(rendered - fv) <= 0.2 * std::abs(fv));
    }
    // Where the edge matters, the rendering is nearer the solution than the 1D model.
    if (std::abs(wide - fv) > 0.03 * std::abs(fv)) CHECK(std::abs(rendered - fv) < 0.7 * std::abs(wide - fv));
  }
}

TEST_CASE("Lateral heat flow: the factor is 1 inside a wide defect, 1/2 on its edge, and falls when size nears depth", "[scene][lateral]") {
  const double f = 0.1;
  const sim::LateralContrastMap wide(kLaminate, 1, {40, false, 1.0}, f);
  CHECK(std::abs(wide.at(0, 0) - 1.0) < 0.01);
  CHECK(std::abs(wide.at(-15, 20) - 1.0) < 0.01);
  // A straight edge (a 40 mm radius is straight over the kernel): half, by symmetry.
  CHECK(std::abs(wide.at(40, 0) - 0.5) < 0.03);
  CHECK(std::abs(wide.at(0, 40) - 0.5) < 0.03);
  CHECK(std::abs(wide.at(55, 0)) < 0.01);

  // Fibres conduct four times faster along: the heat reaches further along them.
  const sim::LateralContrastMap fibres(kLaminate, 4, {10, true, 1.0}, f);
  CHECK(std::abs(fibres.at(11.5, 0)) > 1.5 * std::abs(fibres.at(0, 11.5)));

  // Not monotonic in size (the kernel is a damped wave: |F| reaches 1.02 at a
  // diameter of 4 depths), but within 2 % of the 1D limit from a diameter of 8
  // depths or diffusion lengths, whichever is longer, and far below it once the
  // diameter nears the depth; more so deeper and at lower frequencies.
  for (double depth : {0.5, 1.0, 1.5, 2.0}) {
    for (double frequency : {0.05, 0.1, 0.4}) {
      const double scale = std::max(depth, thermal_diffusion_length_mm(kLaminate.diffusivity_mm2_s, frequency));
      const double centre = std::abs(sim::LateralContrastMap(kLaminate, 1, {4 * scale, false, depth}, frequency).at(0, 0));
      INFO("8 scales across at " << depth << " mm, " << frequency << " Hz: " << centre);
      CHECK(std::abs(centre - 1) < 0.02);
    }
  }
  const auto centre = [&](double radius, double depth, double frequency) {
    return std::abs(sim::LateralContrastMap(kLaminate, 1, {radius, false, depth}, frequency).at(0, 0));
  };
  CHECK(centre(1.5, 2.0, f) < 0.6);
  CHECK(centre(1.5, 2.0, f) < centre(1.5, 1.0, f));
  CHECK(centre(1.5, 1.5, 0.05) < centre(1.5, 1.5, 0.4));
}

TEST_CASE("Lateral heat flow: the transfer is 1 at kappa 0 and falls as exp(-s d) for short waves", "[scene][lateral]") {
  const double thickness = 4, alpha = 0.4, depth = 1, f = 0.1;
  CHECK(std::abs(sim::buried_jump_transfer(thickness, alpha, depth, 0, f) - 1.0) < 1e-12);
  // A wave much shorter than the depth does not see the back wall: the slab's
  // quadrupoles give exp(-s d), over the 1D limit sinh(q (L - d)) / sinh(q L).
  const std::complex<double> q = std::sqrt(std::complex<double>(0, 2 * std::numbers::pi * f / alpha));
  const std::complex<double> one_d = std::sinh(q * (thickness - depth)) / std::sinh(q * thickness);
  for (double kappa : {5.0, 20.0}) {
    const std::complex<double> s = std::sqrt(kappa * kappa + q * q);
    const std::complex<double> expected = std::exp(-s * depth) / one_d;
    CHECK(std::abs(sim::buried_jump_transfer(thickness, alpha, depth, kappa * kappa, f) / expected - 1.0) < 1e-6);
  }
}

// The depth inversion's lateral model (reconstruction/model/thermal.hpp
// LateralCentreFactor) is the product's own: a Hankel transform of the footprint
// in each direction, where the renderer transforms a grid in two dimensions. Both
// are first order in the defect; the finite-volume solution below is not.
TEST_CASE("Lateral heat flow: the inversion's centre factor is the renderer's, computed its own way", "[scene][lateral][thermal]") {
  for (const double anisotropy : {1.0, 4.0}) {
    for (const auto& [diameter, depth] : {std::pair{5.0, 1.2}, std::pair{12.0, 1.0}, std::pair{3.0, 1.5}, std::pair{40.0, 0.5}}) {
      for (const double f : {0.4, 0.1, 0.05}) {
        INFO(diameter << " mm across at " << depth << " mm, " << f << " Hz, anisotropy " << anisotropy);
        const std::complex<double> product = LateralCentreFactor(diameter, anisotropy).at(kLaminate, depth, f);
        const std::complex<double> rendered =
            sim::LateralContrastMap(kLaminate, anisotropy, {diameter / 2, false, depth}, f).at(0, 0);
        INFO("inversion " << product << ", renderer " << rendered);
        CHECK(std::abs(product - rendered) < 5e-3);  // the renderer's grid of 0.25 mm: measured within 3e-3
      }
    }
  }
  // A disc 40 mm across at 0.5 mm is the 1D limit.
  CHECK(std::abs(LateralCentreFactor(40, 4).at(kLaminate, 0.5, 0.1) - 1.0) < 0.01);
}

TEST_CASE("Lateral heat flow: narrow discs of the finite-volume solution invert to their depth", "[scene][lateral][thermal]") {
  // Physics the inversion does not share: the finite-volume solution with a PTFE
  // film's resistance (6e-4 m^2 K/W, the reference ptfe_film's) and an air gap's
  // (1.9e-3, air_gap's) on discs 4 to 6 depths across, at the demo plan's
  // frequencies, with a noise sigma of 2 mrad. The outline is taken 20 % wider than
  // the disc, as the half level of a narrow defect's blurred contrast lies outside
  // its edge.
  constexpr double kHr = 0.08, kHz = 0.025, kOuter = 24;
  const std::vector<double> frequencies{0.4, 0.1, 0.05};
  const std::vector<double> sigmas(3, 0.002);
  std::vector<std::complex<double>> sound_fv;
  for (const double f : frequencies) sound_fv.push_back(finite_volume_centre(kLaminate, {0, 1, 0}, f, kHr, kHz, kOuter));
  for (const Disc& disc : {Disc{2.5, 1.2, 6e-4}, Disc{2.0, 1.0, 6e-4}, Disc{2.5, 1.2, 1.9e-3}, Disc{3.0, 1.0, 1.9e-3}}) {
    INFO("disc " << 2 * disc.radius_mm << " mm across at " << disc.depth_mm << " mm, " << disc.resistance_m2k_w << " m^2 K/W");
    std::vector<double> contrasts;  // phase-image sign, the inversion's input
    for (std::size_t i = 0; i < frequencies.size(); ++i) {
      const double f = frequencies[i];
      const double fv = -std::arg(finite_volume_centre(kLaminate, disc, f, kHr, kHz, kOuter) / sound_fv[i]);
      const std::complex<double> sound = layered_surface_response(sound_stack(kLaminate), f);
      const std::complex<double> flawed =
          layered_surface_response(resistance_stack(kLaminate, disc.depth_mm, disc.resistance_m2k_w), f);
      const double lateral = -std::arg(1.0 + LateralCentreFactor(2 * disc.radius_mm, 1).at(kLaminate, disc.depth_mm, f) *
                                                 (flawed / sound - 1.0));
      const double one_d = -one_d_contrast(kLaminate, disc, f);
      INFO(f << " Hz: finite volume " << fv << ", lateral model " << lateral << ", 1D " << one_d << " rad");
      // Where the edge matters, the lateral model is nearer the solution than the 1D
      // one (measured: within 11 % at 0.4 and 0.1 Hz; at 0.05 Hz, a diffusion length
      // of 1.6 mm, 12-25 % high where the 1D model is 35-94 % high).
      if (std::abs(one_d - fv) > 0.1 * std::abs(fv)) CHECK(std::abs(lateral - fv) < std::abs(one_d - fv));
      contrasts.push_back(fv);
    }
    const DepthEstimate lateral = invert_depth(kLaminate, frequencies, contrasts, sigmas, {2.4 * disc.radius_mm, 1});
    const DepthEstimate one_d = invert_depth(kLaminate, frequencies, contrasts, sigmas);
    INFO("lateral: " << lateral.depth_mm << " +- " << lateral.uncertainty_mm << " mm as " << lateral.kind << ", "
                     << lateral.diameter_mm << " mm across, chi^2 " << lateral.chi2 << "; 1D: " << one_d.depth_mm << " mm as "
                     << one_d.kind << ", chi^2 " << one_d.chi2);
    REQUIRE(lateral.valid);
    CHECK(lateral.constrained);
    CHECK(std::abs(lateral.depth_mm - disc.depth_mm) <= std::max(0.25 * disc.depth_mm, 0.3));
    if (disc.resistance_m2k_w > 1e-3) {
      // The 1D model cannot explain an air gap this narrow (chi^2 380-530 for 3
      // contrasts); the lateral one can, within its first order (2-11).
      CHECK(lateral.kind == "air_gap");
      CHECK(lateral.chi2 < one_d.chi2 / 10);
    }
  }
}

TEST_CASE("Lateral heat flow: the demo's narrow air gap as rendered inverts to its depth", "[scene][lateral][thermal]") {
  // D8 of config/scenes/demo.yaml: an air gap 5 mm across at 1.2 mm, fibres four
  // times faster along, contrasts as the renderer gives them at the centre, less a
  // fifth for the camera's and the mesh's sampling (the demo's core contrasts were
  // 79-83 % of the centre's at 0.1 and 0.05 Hz), sigmas of the demo's layers. Its
  // outline in the demo was 6.0 mm across.
  const Laminate demo{4, 0.6, 0.4};
  const std::vector<double> frequencies{0.4, 0.1, 0.05}, sigmas{0.0116, 0.0043, 0.0031};
  const InsertKind& air = *find_insert("air_gap");
  std::vector<double> contrasts;
  for (const double f : frequencies) {
    const std::complex<double> sound = layered_surface_response(sound_stack(demo), f);
    const std::complex<double> flawed = layered_surface_response(insert_stack(demo, air, 1.2), f);
    const std::complex<double> factor = sim::LateralContrastMap(demo, 4, {2.5, false, 1.2}, f).at(0, 0);
    contrasts.push_back(-0.8 * std::arg(1.0 + factor * (flawed / sound - 1.0)));
  }
  const DepthEstimate e = invert_depth(demo, frequencies, contrasts, sigmas, {6.0, 4});
  const DepthEstimate one_d = invert_depth(demo, frequencies, contrasts, sigmas);
  INFO("lateral: " << e.depth_mm << " +- " << e.uncertainty_mm << " mm as " << e.kind << ", " << e.diameter_mm
                   << " mm across; 1D: " << one_d.depth_mm << " mm as " << one_d.kind);
  REQUIRE(e.valid);
  CHECK(e.wide_enough);
  CHECK(e.constrained);
  CHECK(e.kind == "air_gap");
  CHECK(std::abs(e.depth_mm - 1.2) <= 0.3);
  CHECK(std::abs(one_d.depth_mm - 1.2) > 0.3);  // what the 1D model alone made of it
}
