#pragma once

#include <Eigen/Core>

#include <complex>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <unordered_map>
#include <vector>

#include "config/scene.hpp"
#include "core/clock.hpp"
#include "reconstruction/camera/projection.hpp"
#include "reconstruction/geometry/rigid.hpp"
#include "reconstruction/mesh/mesh.hpp"
#include "reconstruction/model/texture.hpp"
#include "reconstruction/model/thermal.hpp"
#include "sim/scene/lateral_heat_flow.hpp"
#include "sim/scene/scene_geometry.hpp"

// What the IR camera of the simulated cell sees: the part seen from the robot's
// true pose through the true lens, heated by the lamps' radiated power, with the
// scene's subsurface defects in it by thermal-wave theory (1D layer stacks shaped
// by the lateral heat flow around each defect, lateral_heat_flow.hpp), the
// projector's laser marks, a slow warm-up, sensor noise and 14-bit digitisation,
// and the error sources of a real cell that the scene switches on: the real part
// off its CAD mesh, the projector's pose error and jitter, laser spots heated by
// their power and dwell, the camera's fixed pattern, bad pixels and NUC drift, and
// the lamps' pattern and drift. Defects are thin layers in the laminate (thermal
// quadrupoles, reconstruction/model/thermal.hpp).
//
// Geometry, visibility and each pixel's complex response at the excitation
// frequency are computed once per field and frequency; a frame is one pass over
// the pixels: T = ambient + dc * W(t) + Re{H * c(t)} + marks + noise, where c(t) is
// the lamps' power phasor at t and W(t) the mean-power warm-up (superposed
// constant-flux rises of a semi-infinite body).
namespace thermocell::sim {

struct LitMark {
  Eigen::Vector3d point_in_part = Eigen::Vector3d::Zero();  // as commanded
  double size_mm = 2;  // diameter of the projected circle or cross
  // When it was lit, for the spot's heating; the epoch: long enough ago to be steady.
  Clock::time_point lit_at{};
  // A stretch of a drawn line rather than a mark: its share of the laser power and
  // the spacing of the stretches (mm); 0 for a mark.
  double power_share = 1;
  double line_spacing_mm = 0;
  std::size_t projector = 0;  // which of the cell's projectors lights it
};

// A figure the projector draws as a line (a defect's outline, thermocellctl project):
// it scans the figure over and over, so each stretch gets the laser power's share
// of its length.
struct LitPolyline {
  std::vector<Eigen::Vector3d> points_in_part;  // as commanded, in order; closed by repeating the first
  Clock::time_point lit_at{};
  std::size_t projector = 0;
};

// The world around the camera, in-process; an empty function means "absent".
struct SceneSources {
  std::function<Rigid3d(Clock::time_point)> base_from_flange;  // the robot's true pose
  std::function<double(Clock::time_point)> lamp_power_pct;      // radiated power
  std::function<std::vector<LitMark>()> lit_marks;               // what the projector shows
  std::function<std::vector<LitPolyline>()> lit_polylines;       // and draws as lines
};

struct SceneStatistics {
  std::uint64_t frames = 0;
  std::uint64_t field_builds = 0;      // geometry computed (a new pose)
  std::uint64_t frequency_builds = 0;  // responses computed (a new pose or frequency)
  double last_build_ms = 0;
  double last_frame_ms = 0;
};

class ThermalScene {
 public:
  // Part coordinates are the robot's base frame (as in plans); the true
  // flange_from_cam is the calibrated one times the scene's calibration error.
  // `projector_origins`: where the cell's projectors stand, in its order (a
  // LitMark's `projector`); empty: one, at the scene's projector.position_mm.
  ThermalScene(config::SceneConfig scene, const Rigid3d& calibrated_flange_from_cam, SceneSources sources,
               const Clock& clock, const std::vector<Eigen::Vector3d>& projector_origins = {});

  // The one input the simulated world takes from the plan rather than from the
  // wire: in the setpoint profile the lamp controller sees only setpoints, and the
  // thermal-wave response depends on the frequency. 0: no periodic response.
  void set_excitation_frequency(double frequency_hz);
  // Without a robot source: a camera fixed at this pose (tests, the bench).
  void set_fixed_camera(const Rigid3d& cam_from_part);

  int width() const { return scene_.camera.true_intrinsics.width_px; }
  int height() const { return scene_.camera.true_intrinsics.height_px; }

  // The frame at time t, Mono16, `width` x `height` pixels written with `stride_px`
  // (pixels outside the intrinsics' size are ambient). Thread-safe.
  void render(Clock::time_point t, std::uint16_t* pixels, int width, int height, std::size_t stride_px);

  // A field's lock-in images computed in memory instead of demodulated from frames
  // (the POD study, sim/pod/pod_study.hpp): per pixel the response at the frequency
  // to a lamp swing of `swing_pct` about its mean, lagged by the filament's time
  // constant, through the camera's fixed-pattern gain, plus the noise the
  // demodulator leaves of the NETD and the 14-bit rounding after `frames` frames
  // (sigma sqrt(2 / frames) on each quadrature), seeded by `seed`. Stuck pixels
  // read no modulation. What it leaves out: the drifts and the warm-up, which the
  // demodulator's offset and drift terms take out of a record, the laser marks, and
  // the frames' timing. Amplitude in counts, phase lag positive, as LockInResult.
  // For a scene without a robot source: the camera stays at `cam_from_part`.
  LayerImages lockin_images(const Rigid3d& cam_from_part, double frequency_hz, double swing_pct, int frames,
                            std::uint64_t seed);

  // Truth, for tests and the dry-run report.
  Rigid3d true_cam_from_part(Clock::time_point t) const;
  std::optional<Eigen::Vector2d> true_pixel_of(const Eigen::Vector3d& point_in_part, Clock::time_point t) const;
  // Where the projector truly lights a commanded point: off by its pose error and
  // jitter, on the real surface.
  Eigen::Vector3d true_mark_point(const Eigen::Vector3d& commanded, std::size_t projector = 0) const;
  // Apparent heating of a lit mark's centre after `dwell_s` (K).
  double spot_rise_k(const Eigen::Vector3d& commanded, double size_mm, double dwell_s) const;
  double counts_per_kelvin() const { return scene_.camera.counts_per_kelvin; }
  double counts_at_ambient() const { return kAmbientCounts; }
  SceneStatistics statistics() const;
  const config::SceneConfig& scene() const { return scene_; }
  const Mesh& mesh() const { return mesh_; }  // the real surface

  static constexpr double kAmbientCounts = 2000;
  // Camera motion below these keeps the built field (thermal_scene.cpp says why).
  static constexpr double kRebuildTranslationMm = 0.02;
  static constexpr double kRebuildRotationRad = 2e-5;  // ambient sits here, leaving room for cold and hot

 private:
  struct Defect {
    Eigen::Vector3d center, normal, along, across;  // on the real surface; along = fibre direction in the tangent plane
    LateralFootprint footprint;
    double reach_mm = 0;  // of its heat, at any frequency
    std::vector<ThermalLayer> stack;
  };
  struct MarkSpot {  // a mark where it truly falls, its heating and footprint
    Eigen::Vector3d point = Eigen::Vector3d::Zero();
    double rise_k = 0;
    Eigen::Matrix2d covariance_mm2 = Eigen::Matrix2d::Identity();  // in the tangent basis t1, t2
    Eigen::Vector3d t1 = Eigen::Vector3d::UnitX(), t2 = Eigen::Vector3d::UnitY();
  };
  struct WarmInterval {
    Clock::time_point on, off;  // off == on: still on
    double mean_pct = 0;
    std::uint64_t samples = 0;
  };

  void build_field(const Rigid3d& cam_from_part);  // mutex held
  void build_field_if_moved(const Rigid3d& cam_from_part);  // mutex held
  void build_frequency();                          // mutex held
  // The lateral maps of the field's defects at the frequency, made before a frame
  // takes the scene's lock (mutex not held).
  void prepare_lateral_maps(Clock::time_point t);
  const LateralContrastMap& lateral_map(std::size_t defect, double frequency_hz);  // made once
  void update_lamps(Clock::time_point t, double power_pct);
  double warm_up(Clock::time_point t) const;       // W(t): sum of mean % * sqrt-time terms, s^0.5
  SurfacePoint nominal_surface_near(const Eigen::Vector3d& p) const;  // cached per commanded point
  // A projector pose error, pointing jitter or a real surface off the mesh: marks do
  // not land where they are commanded.
  bool marks_leave_command() const;
  MarkSpot mark_spot(const LitMark& mark, double dwell_s) const;
  struct ImageSpot {
    double u, v;
    Eigen::Matrix2d inverse_px2;  // of the spot's covariance in pixels
    double rise_counts;
  };
  std::vector<ImageSpot> image_spots(Clock::time_point t, const Rigid3d& cam_from_part, const std::vector<LitMark>& marks) const;
  void add_spots(const std::vector<ImageSpot>& spots, std::uint16_t* pixels, int width, int height, std::size_t stride_px) const;
  const ProjectorModel& projector_model(std::size_t projector) const;  // the last for an index beyond
  // A drawn line as marks a beam's radius apart, each with its share of the power.
  std::vector<LitMark> line_marks(const std::vector<LitPolyline>& lines) const;
  double hours_since_start(Clock::time_point t) const;
  Rigid3d camera_pose(Clock::time_point t) const;

  config::SceneConfig scene_;
  Rigid3d true_flange_from_cam_;
  SceneSources sources_;
  const Clock& clock_;
  Mesh nominal_;
  SurfaceDeviation deviation_;
  Mesh mesh_;  // the real surface
  MeshIndex index_;
  std::vector<ProjectorModel> projector_models_;  // one per projector of the cell
  double effusivity_ = 0;
  std::vector<PlacedDefect> placed_;
  std::vector<Defect> defects_;
  std::vector<float> noise_;  // N(0, 1), read at an offset seeded by the field and the frame in it
  // The camera's fixed pattern: per pixel gain and offset (counts), its NUC drift
  // per hour (counts), bad pixels (stuck count, or -1).
  std::vector<float> pixel_gain_, pixel_offset_, pixel_drift_;
  std::vector<std::int32_t> stuck_;
  std::vector<float> lamp_pattern_;  // the lamps' smooth non-uniformity, a factor per pixel
  std::vector<Eigen::Vector2f> rays_;  // undistorted normalised ray of each pixel; NaN outside the lens model

  mutable std::mutex mutex_;
  FieldProjector projector_;
  std::optional<Rigid3d> fixed_cam_from_part_;
  std::optional<Rigid3d> field_pose_;  // cam_from_part of the built field
  double frequency_hz_ = 0;
  double built_frequency_hz_ = -1;
  // Per pixel, for the built field.
  std::vector<float> gain_;         // apparent K per W/m^2 of flux per % of lamp power (0 off the part)
  std::vector<std::int16_t> defect_;          // the nearest planted defect whose heat reaches the pixel, or -1
  std::vector<Eigen::Vector2f> tangent_mm_;  // the pixel in that defect's frame (along, across the fibres)
  std::vector<float> depth_mm_;     // camera distance, for the marks' size
  // Per pixel, for the built field and frequency.
  std::vector<float> re_, im_;
  std::vector<std::size_t> field_defects_;  // the planted defects the built field shows
  std::mutex lateral_mutex_;  // guards lateral_maps_ only: never held with mutex_ taken after it
  std::map<std::pair<std::size_t, double>, LateralContrastMap> lateral_maps_;  // per defect and frequency
  std::vector<WarmInterval> warm_;
  std::optional<Clock::time_point> start_;  // the first frame: the job's hour 0 for the drifts
  std::uint64_t field_key_ = 0;  // the built field's pose, hashed
  std::unordered_map<std::uint64_t, std::uint64_t> frames_per_pose_;
  mutable std::mutex surface_mutex_;
  mutable std::vector<std::pair<Eigen::Vector3d, SurfacePoint>> surface_cache_;
  SceneStatistics stats_;
};

}  // namespace thermocell::sim
