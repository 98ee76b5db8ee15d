// The thermal scene simulator, checked with thermocell's own demodulator and spot
// detector: a scene no code knows (a flat plate with three air gaps at 0.4, 1.0
// and 3.5 mm) is rendered from a fixed camera and demodulated; each defect must
// appear at the pixel its 3D position projects to, with the phase contrast that
// one-dimensional thermal-wave theory of a thin air layer predicts, and the one
// beyond 3 mu invisible.
#include <catch2/catch.hpp>

#include <opencv2/core.hpp>

#include <cmath>
#include <numbers>
#include <vector>

#include "config/load.hpp"
#include "reconstruction/camera/camera.hpp"
#include "reconstruction/geometry/frames.hpp"
#include "reconstruction/lockin/lockin.hpp"
#include "reconstruction/spots/spots.hpp"
#include "reconstruction/model/thermal.hpp"
#include "sim/robot/robot_simulator.hpp"
#include "sim/scene/thermal_scene.hpp"
#include "tests/support/field_render.hpp"
#include "tests/support/plate_scene.hpp"
#include "tests/support/temp_dir.hpp"

using namespace thermocell;

namespace {

constexpr double kFrequency = 0.1;  // mu = 1.13 mm in the plate scene

using test::plate_scene;

double wrap(double a) { return std::remainder(a, 2 * std::numbers::pi); }

}  // namespace

TEST_CASE("Thermal scene: defects appear where they project, with the layered thermal-wave contrast, the deepest unseen", "[scene]") {
  const ManualClock clock;
  sim::SceneSources sources;
  sources.lamp_power_pct = [](Clock::time_point t) {
    const double s = to_seconds(t);
    return s < 0 ? 0.0 : 50 + 40 * std::cos(2 * std::numbers::pi * kFrequency * s);
  };
  sim::ThermalScene scene(plate_scene(), Rigid3d(), sources, clock);
  const Rigid3d cam_from_part = test::camera_above(Eigen::Vector3d(0, 0, 0), 550);
  scene.set_fixed_camera(cam_from_part);
  scene.set_excitation_frequency(kFrequency);
  const int w = scene.width(), h = scene.height();

  LockInSettings settings;
  settings.width = w;
  settings.height = h;
  settings.frequency_hz = kFrequency;
  settings.phase_reference_s = 0;
  settings.transient_periods = 3;  // the thesis plan at 0.1 Hz: the warm-up curvature has settled
  settings.measurement_periods = 3;
  LockInDemodulator demodulator(settings);
  std::vector<std::uint16_t> frame(static_cast<std::size_t>(w) * h);
  const double fps = 20 * kFrequency;
  std::uint16_t max_count = 0;
  for (int k = 0; k <= 120; ++k) {
    const double t = k / fps;
    scene.render(Clock::time_point(std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(t))),
                 frame.data(), w, h, static_cast<std::size_t>(w));
    max_count = std::max(max_count, *std::max_element(frame.begin(), frame.end()));
    demodulator.add_frame(frame.data(), static_cast<std::size_t>(w), static_cast<std::uint64_t>(k + 1), t);
  }
  CHECK(max_count <= 16383);  // 14-bit digitisation
  const LockInResult result = demodulator.finish();
  REQUIRE(result.valid);
  const auto phase_at = [&](double u, double v) {
    return static_cast<double>(result.phase[static_cast<std::size_t>(std::lround(v)) * w + std::lround(u)]);
  };
  CHECK(scene.statistics().field_builds == 1);  // one pose: geometry computed once

  // Sound material, between the defects: the semi-infinite 45 degrees corrected for
  // the back wall at 5 mm (4.4 mu: negligible). The defects are air layers of
  // 0.05 mm in the laminate (the layered model, checked against closed forms in
  // thermal_test.cpp).
  const config::ThermalMaterial& m = scene.scene().material;
  const Laminate laminate{m.thickness_mm, m.conductivity_w_mk, m.diffusivity_mm2_s};
  const double sound_lag = -std::arg(layered_surface_response(sound_stack(laminate), kFrequency));
  const auto sound_px = scene.true_pixel_of(Eigen::Vector3d(-27.5, -30, 0), {});
  REQUIRE(sound_px);
  CHECK(std::abs(wrap(phase_at(sound_px->x(), sound_px->y()) - sound_lag)) < 1.0 * std::numbers::pi / 180);

  for (const auto& d : scene.scene().defects) {
    INFO(d.id << " at depth " << d.depth_mm << " mm");
    const auto px = scene.true_pixel_of(d.center_in_part, {});
    REQUIRE(px);
    const double predicted = -insert_phase_contrast_rad(laminate, *find_insert("air_gap"), d.depth_mm, kFrequency);
    // Mean contrast over the central 3 x 3 pixels.
    double measured = 0;
    for (int dv = -1; dv <= 1; ++dv) {
      for (int du = -1; du <= 1; ++du) measured += wrap(phase_at(px->x() + du, px->y() + dv) - sound_lag) / 9;
    }
    const double measured_deg = std::abs(measured) * 180 / std::numbers::pi;
    if (d.depth_mm < 2) {
      // 8 mm radius over 0.4 or 1 mm depth: the one-dimensional contrast, within 15 % and the noise.
      CHECK(std::abs(measured - predicted) < 0.15 * std::abs(predicted) + 0.5 * std::numbers::pi / 180);
      // Not monotonic in depth: a thin air layer at 0.4 mm shows less at 0.1 Hz than one
      // at 1 mm (the model's near-surface lobe), so the contrast is checked per defect.
      CHECK(measured_deg > 2);
      // Where: the centroid of the pixels above half the contrast lies on the projected centre.
      double su = 0, sv = 0, sw = 0;
      for (int v = static_cast<int>(px->y()) - 50; v <= px->y() + 50; ++v) {
        for (int u = static_cast<int>(px->x()) - 50; u <= px->x() + 50; ++u) {
          const double c = std::abs(wrap(phase_at(u, v) - sound_lag));
          if (c > 0.5 * std::abs(predicted)) {
            su += u;
            sv += v;
            sw += 1;
          }
        }
      }
      REQUIRE(sw > 100);
      CHECK(std::hypot(su / sw - px->x(), sv / sw - px->y()) < 1.0);
    } else {
      // 3.1 mu deep: lost in the noise.
      CHECK(measured_deg < 0.5);
    }
  }
}

TEST_CASE("Thermal scene: a laser mark shows before the lamps heat, where its 3D point projects", "[scene]") {
  const ManualClock clock;
  const Eigen::Vector3d point(31.5, -22.25, 0);
  sim::SceneSources sources;
  sources.lit_marks = [&] { return std::vector<sim::LitMark>{{point, 2.0}}; };
  config::SceneConfig s = plate_scene();
  s.camera.calibration_error = from_kuka({0.4, -0.3, 0.2, 0.03, -0.02, 0.01});
  // The camera on a flange: the true flange_from_cam carries the calibration error.
  const Rigid3d flange_from_cam = from_kuka({17.711, 38.240, 705.076, 150.584, -0.236, -35.485});
  const Rigid3d base_from_cam = test::camera_above(Eigen::Vector3d(10, 0, 0), 550).inverse();
  const Rigid3d base_from_flange = base_from_cam * flange_from_cam.inverse();
  sources.base_from_flange = [&](Clock::time_point) { return base_from_flange; };
  sim::ThermalScene scene(s, flange_from_cam, sources, clock);
  const int w = scene.width(), h = scene.height();
  cv::Mat frame(h, w, CV_16UC1);
  scene.render({}, frame.ptr<std::uint16_t>(), w, h, static_cast<std::size_t>(w));

  const auto truth = scene.true_pixel_of(point, {});
  REQUIRE(truth);
  // The calibration error moves the mark away from where the calibrated camera would put it.
  const Eigen::Vector3d nominal = base_from_cam.inverse() * point;
  const Eigen::Vector2d nominal_px = project(s.camera.true_intrinsics, nominal);
  CHECK((nominal_px - *truth).norm() > 0.5);

  const SpotDetection found = test::detect_near(frame, *truth, 20);
  REQUIRE(found.found);
  CHECK((found.spot.pixel - *truth).norm() < 0.2);
}

TEST_CASE("Thermal scene: seen from the simulated robot's true pose, not the one it reports", "[scene]") {
  const ManualClock clock;
  config::SceneConfig s = plate_scene();
  s.material.in_plane_anisotropy = 4;  // elliptical spots along x
  const Rigid3d flange_from_cam = from_kuka({17.711, 38.240, 705.076, 150.584, -0.236, -35.485});
  // Put the robot where its camera looks down at the plate from 550 mm.
  const Rigid3d base_from_cam = test::camera_above(Eigen::Vector3d(0, 0, 0), 550).inverse();
  sim::RobotSimulatorOptions options;
  options.home = base_from_cam * flange_from_cam.inverse();
  const sim::RobotSimulator robot(options, clock);  // not started: no network needed for its poses
  const Eigen::Vector3d point(20, -15, 0);
  sim::SceneSources sources;
  sources.base_from_flange = [&](Clock::time_point t) { return robot.true_pose_at(t); };
  sources.lit_marks = [&] { return std::vector<sim::LitMark>{{point, 2.0}}; };
  sim::ThermalScene scene(s, flange_from_cam, sources, clock);
  cv::Mat frame(scene.height(), scene.width(), CV_16UC1);
  scene.render(clock.now(), frame.ptr<std::uint16_t>(), scene.width(), scene.height(), static_cast<std::size_t>(scene.width()));

  const auto truth = scene.true_pixel_of(point, clock.now());
  REQUIRE(truth);
  const Eigen::Vector2d believed = project(s.camera.true_intrinsics, base_from_cam.inverse() * point);
  // 0.5-2.6 mm of robot error at 0.28 mm per pixel: the spot is pixels away from where
  // the robot's own pose puts it.
  CHECK((believed - *truth).norm() > 1.5);
  const SpotDetection found = test::detect_near(frame, *truth);
  REQUIRE(found.found);
  CHECK((found.spot.pixel - *truth).norm() < 0.2);
  // Elongated along the fibres (x in the part, u in this image).
  CHECK(found.spot.sigma_major_px > 1.2 * found.spot.sigma_minor_px);
  CHECK(std::abs(std::cos(found.spot.angle_rad)) > 0.95);
}

namespace {

std::vector<std::uint16_t> render_at(sim::ThermalScene& scene, double seconds) {
  std::vector<std::uint16_t> frame(static_cast<std::size_t>(scene.width()) * scene.height());
  scene.render(Clock::time_point(std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds))),
               frame.data(), scene.width(), scene.height(), static_cast<std::size_t>(scene.width()));
  return frame;
}

}  // namespace

TEST_CASE("Thermal scene: the camera's fixed pattern, bad pixels and NUC drift, the same for a seed", "[scene]") {
  const ManualClock clock;
  config::SceneConfig s = plate_scene();
  s.camera.fpn_offset_mk = 30;
  s.camera.bad_pixels = 20;
  s.camera.nuc_drift_mk_per_h = 1000;
  const Rigid3d cam_from_part = test::camera_above(Eigen::Vector3d(0, 0, 0), 550);
  sim::ThermalScene scene(s, Rigid3d(), {}, clock), twin(s, Rigid3d(), {}, clock);
  scene.set_fixed_camera(cam_from_part);
  twin.set_fixed_camera(cam_from_part);
  config::SceneConfig other_seed = s;
  other_seed.seed = s.seed + 1;
  sim::ThermalScene other(other_seed, Rigid3d(), {}, clock);
  other.set_fixed_camera(cam_from_part);

  // Without lamps a frame is ambient, the fixed pattern and the noise. The mean of
  // 16 frames leaves the pattern (30 mK = 3 counts) and a quarter of the noise.
  const std::size_t n = static_cast<std::size_t>(scene.width()) * scene.height();
  std::vector<double> mean(n, 0);
  std::vector<std::uint16_t> first;
  std::size_t same_as_twin = 0, same_as_other = 0;
  for (int k = 0; k < 16; ++k) {
    const auto frame = render_at(scene, k * 0.02);
    const auto twin_frame = render_at(twin, k * 0.02);
    const auto other_frame = render_at(other, k * 0.02);
    if (k == 0) first = frame;
    for (std::size_t i = 0; i < n; ++i) {
      mean[i] += frame[i] / 16.0;
      same_as_twin += frame[i] == twin_frame[i];
      same_as_other += frame[i] == other_frame[i];
    }
  }
  CHECK(same_as_twin == 16 * n);      // the same scene and seed: the same frames
  CHECK(same_as_other < 16 * n / 2);  // another seed: other noise and pattern
  double square = 0;
  std::size_t working = 0;
  for (double m : mean) {
    const double d = m - sim::ThermalScene::kAmbientCounts;
    if (std::abs(d) > 30) continue;  // a stuck pixel
    square += d * d;
    ++working;
  }
  const double spread = std::sqrt(square / static_cast<double>(working));
  // sqrt(3^2 + (2.2 / 4)^2) = 3.05 counts.
  CHECK(spread == Approx(3.05).margin(0.15));

  // Stuck pixels: the same count in frames whose noise differs.
  const auto later = render_at(scene, 1.0);
  std::size_t stuck = 0;
  for (std::size_t i = 0; i < n; ++i) stuck += first[i] == later[i] && std::abs(first[i] - 2000) > 30;
  CHECK(stuck >= 15);
  CHECK(stuck <= 20);

  // An hour later the offsets have drifted by about half the rate on average (half
  // of the drift is common to the array): 1000 mK/h -> about 50 counts.
  const auto hour = render_at(scene, 3600.0);
  double drift = 0;
  for (std::size_t i = 0; i < n; ++i) drift += (static_cast<double>(hour[i]) - first[i]) / static_cast<double>(n);
  CHECK(drift == Approx(50).margin(5));
}

TEST_CASE("Thermal scene: a laser spot heats by its power and dwell as the Gaussian source solution", "[scene]") {
  const ManualClock clock;
  config::SceneConfig s = plate_scene();
  s.projector.laser_power_mw = 2;
  s.projector.beam_diameter_mm = 1;
  const sim::ThermalScene scene(s, Rigid3d(), {}, clock);
  const Eigen::Vector3d point(10, 5, 0);
  const config::ThermalMaterial& m = s.material;
  // The instantaneous Gaussian surface source on a semi-infinite body (Carslaw and
  // Jaeger 10.2), integrated over the dwell by the midpoint rule: the centre rise
  // of 2 P / (rho c) / (2 pi (s^2 + 2 alpha tau)) / sqrt(4 pi alpha tau), seen
  // through the emissivity.
  const double s_m = std::hypot(2.0 / 4, 1.0 / 4) * 1e-3, alpha = m.diffusivity_mm2_s * 1e-6;
  const double rho_c = m.conductivity_w_mk / alpha, power = 2e-3 * m.emissivity;
  const auto numeric = [&](double dwell) {
    const int steps = 200000;
    double sum = 0;
    for (int i = 0; i < steps; ++i) {
      // tau = dwell * x^2 takes the 1/sqrt(tau) singularity out of the integrand.
      const double x = (i + 0.5) / steps, tau = dwell * x * x, dtau = 2 * dwell * x / steps;
      sum += 2 * power / rho_c / (2 * std::numbers::pi * (s_m * s_m + 2 * alpha * tau)) /
             std::sqrt(4 * std::numbers::pi * alpha * tau) * dtau;
    }
    return sum * m.emissivity;
  };
  for (double dwell : {0.05, 0.3, 2.0}) {
    INFO("dwell " << dwell << " s");
    CHECK(scene.spot_rise_k(point, 2, dwell) == Approx(numeric(dwell)).epsilon(0.002));
  }
  CHECK(scene.spot_rise_k(point, 2, 0.05) < scene.spot_rise_k(point, 2, 0.3));
  // A beam at 60 degrees to the plate spreads its power: a fainter spot.
  config::SceneConfig slanted = s;
  slanted.projector.position_in_part = Eigen::Vector3d(10 + 3000 * std::sqrt(3.0) / 2, 5, 1500);
  const sim::ThermalScene side(slanted, Rigid3d(), {}, clock);
  CHECK(side.spot_rise_k(point, 2, 0.3) < 0.85 * scene.spot_rise_k(point, 2, 0.3));
}

TEST_CASE("Thermal scene: the projector lights a point off by its pose error, on the real surface", "[scene]") {
  const ManualClock clock;
  config::SceneConfig s = plate_scene();
  const Eigen::Vector3d point(40, -20, 0);
  CHECK((sim::ThermalScene(s, Rigid3d(), {}, clock).true_mark_point(point) - point).norm() == 0);
  s.projector.pose_error = true;
  s.projector.alignment_residual_mm = 0.3;
  s.part_deviation = {0.5, 300};
  const sim::ThermalScene scene(s, Rigid3d(), {}, clock);
  const Eigen::Vector3d lit = scene.true_mark_point(point);
  // Off by about the residual across the plate, and up or down by the deviation.
  const double lateral = std::hypot(lit.x() - point.x(), lit.y() - point.y());
  CHECK(lateral > 0.01);
  CHECK(lateral < 1.0);
  const sim::SurfaceDeviation deviation(s.part_deviation, s.seed);
  CHECK(lit.z() == Approx(deviation.at(point)).margin(0.02));
  // The rendered part is the real surface: its vertices stand off the nominal plate.
  double off = 0;
  for (const auto& v : scene.mesh().vertices) off = std::max(off, static_cast<double>(std::abs(v.z())));
  CHECK(off > 0.2);
  CHECK(off <= 0.5 + 1e-4);
}

TEST_CASE("Thermal scene: lock-in images made in memory are what its frames demodulate to", "[scene][pod]") {
  // The POD study's shortcut (ThermalScene::lockin_images) against the frames the
  // camera would send, demodulated as the cell does, on the same scene with its
  // fixed pattern, bad pixels, lamp pattern and filament lag on.
  config::SceneConfig s = plate_scene();
  s.camera.fpn_gain_pct = 1;
  s.camera.fpn_offset_mk = 30;
  s.camera.bad_pixels = 20;
  s.lamps.time_constant_s = 0.3;
  s.lamps.pattern_nonuniformity_pct = 5;
  const double omega = 2 * std::numbers::pi * kFrequency, swing = 40;
  const ManualClock clock;
  sim::SceneSources sources;
  // The filament's first-order lag of the setpoint's sine, in its steady state.
  sources.lamp_power_pct = [&](Clock::time_point t) {
    const double wt = omega * s.lamps.time_constant_s;
    return 50 + swing / std::sqrt(1 + wt * wt) * std::cos(omega * to_seconds(t) - std::atan(wt));
  };
  sim::ThermalScene framed(s, Rigid3d(), sources, clock);
  const Rigid3d cam_from_part = test::camera_above(Eigen::Vector3d(0, 0, 0), 550);
  framed.set_fixed_camera(cam_from_part);
  framed.set_excitation_frequency(kFrequency);
  const int w = framed.width(), h = framed.height();
  LockInSettings settings{w, h, kFrequency, 0, 3, 3};
  LockInDemodulator demodulator(settings);
  std::vector<std::uint16_t> frame(static_cast<std::size_t>(w) * h);
  const double fps = 20 * kFrequency;
  for (int k = 0; k <= 120; ++k) {
    const double t = k / fps;
    framed.render(Clock::time_point(std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(t))),
                  frame.data(), w, h, static_cast<std::size_t>(w));
    demodulator.add_frame(frame.data(), static_cast<std::size_t>(w), static_cast<std::uint64_t>(k + 1), t);
  }
  const LockInResult demodulated = demodulator.finish();
  REQUIRE(demodulated.valid);
  const int frames = demodulated.stats.frames_used;
  REQUIRE(frames == 60);

  sim::ThermalScene memory(s, Rigid3d(), {}, clock);
  const LayerImages images = memory.lockin_images(cam_from_part, kFrequency, swing, frames, 99);
  REQUIRE(images.amplitude.cols == w);
  REQUIRE(images.amplitude.rows == h);

  // Lit pixels (a tenth of the brightest at least), stuck ones apart.
  const float brightest = *std::max_element(demodulated.amplitude.begin(), demodulated.amplitude.end());
  double ratio_sum = 0, difference_sum = 0, difference2_sum = 0, expected2_sum = 0;
  int lit = 0, stuck = 0;
  const double frame_sigma = std::hypot(s.camera.netd_mk / 1000 * s.camera.counts_per_kelvin, 1 / std::sqrt(12.0));
  const double quadrature_sigma = frame_sigma * std::sqrt(2.0 / frames);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * w + u;
      const float a = images.amplitude.at<float>(v, u);
      if (a == 0) {
        ++stuck;
        CHECK(demodulated.amplitude[i] < 0.01f);  // a stuck pixel does not modulate in the frames either
        continue;
      }
      if (demodulated.amplitude[i] < 0.1f * brightest) continue;
      ++lit;
      ratio_sum += demodulated.amplitude[i] / a;
      const double d = wrap(demodulated.phase[i] - images.phase.at<float>(v, u));
      difference_sum += d;
      difference2_sum += d * d;
      // Each image's phase noise is sigma / A: their difference has twice its variance.
      expected2_sum += 2 * std::pow(quadrature_sigma / a, 2);
    }
  }
  REQUIRE(lit > 100000);
  CHECK(stuck == 20);
  const double ratio = ratio_sum / lit, mean_difference = difference_sum / lit;
  const double rms_ratio =
      std::sqrt((difference2_sum / lit - mean_difference * mean_difference) / (expected2_sum / lit));
  INFO("amplitude ratio " << ratio << ", phase difference " << mean_difference << " rad, its spread over the noise's "
                          << rms_ratio);
  CHECK(std::abs(ratio - 1) < 0.01);
  // One phase offset over the whole field (measured 4 mrad: the warm-up's curvature
  // that the demodulator's drift term leaves), which the reconstruction's referring
  // of each field to its own sound area removes; the rest is the noise, as drawn.
  CHECK(std::abs(mean_difference) < 0.01);
  CHECK(std::abs(rms_ratio - 1) < 0.1);
  // And so the defects' contrasts against the sound laminate are the same.
  const auto patch_phase = [&](const Eigen::Vector3d& point, const auto& phase_at) {
    const auto px = framed.true_pixel_of(point, {});
    REQUIRE(px);
    double sum = 0;
    for (int dv = -2; dv <= 2; ++dv) {
      for (int du = -2; du <= 2; ++du)
        sum += phase_at(static_cast<int>(std::lround(px->x())) + du, static_cast<int>(std::lround(px->y())) + dv);
    }
    return sum / 25;
  };
  const auto framed_phase = [&](int u, int v) {
    return static_cast<double>(demodulated.phase[static_cast<std::size_t>(v) * w + u]);
  };
  const auto memory_phase = [&](int u, int v) { return static_cast<double>(images.phase.at<float>(v, u)); };
  const Eigen::Vector3d sound(-27.5, -30, 0);
  for (const config::PlantedDefect& d : s.defects) {
    if (d.depth_mm > 2) continue;
    const double framed_contrast = wrap(patch_phase(d.center_in_part, framed_phase) - patch_phase(sound, framed_phase));
    const double memory_contrast = wrap(patch_phase(d.center_in_part, memory_phase) - patch_phase(sound, memory_phase));
    INFO(d.id << ": contrast " << framed_contrast << " rad from the frames, " << memory_contrast << " in memory");
    CHECK(std::abs(framed_contrast - memory_contrast) < 0.03 * std::abs(framed_contrast) + 0.002);
  }
}
