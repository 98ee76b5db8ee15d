#include "sim/scene/thermal_scene.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include "config/part_mesh.hpp"
#include "core/error.hpp"
#include "reconstruction/camera/camera.hpp"
#include "reconstruction/lockin/lockin.hpp"
#include "reconstruction/model/thermal.hpp"

namespace thermocell::sim {
namespace {

constexpr double kLampOnPct = 0.5;  // radiated power above this counts as "lamps on" for the warm-up

const InsertKind& insert_of(config::PlantedDefect::Kind kind) {
  const InsertKind* insert = find_insert(config::to_string(kind));
  return insert != nullptr ? *insert : reference_inserts().front();
}

Laminate laminate_of(const config::ThermalMaterial& m) { return {m.thickness_mm, m.conductivity_w_mk, m.diffusivity_mm2_s}; }

std::uint64_t hash_pose(const Rigid3d& pose, std::uint64_t seed) {
  // 1 mm and 1 mrad cells: two runs of one plan put a field's camera within
  // micrometres of each other, so they draw the same noise.
  std::uint64_t h = seed * 0x9E3779B97F4A7C15ull;
  const Eigen::Vector3d t = pose.translation();
  const Eigen::Vector3d r = pose.rotation().vec() * 1000;
  for (double x : {t.x(), t.y(), t.z(), r.x(), r.y(), r.z()}) {
    h ^= static_cast<std::uint64_t>(std::llround(x)) + 0x9E3779B97F4A7C15ull + (h << 6) + (h >> 2);
  }
  return h;
}

double seconds_between(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

}  // namespace

ThermalScene::ThermalScene(config::SceneConfig scene, const Rigid3d& calibrated_flange_from_cam, SceneSources sources,
                           const Clock& clock, const std::vector<Eigen::Vector3d>& projector_origins)
    : scene_(std::move(scene)),
      true_flange_from_cam_(calibrated_flange_from_cam * scene_.camera.calibration_error),
      sources_(std::move(sources)),
      clock_(clock),
      nominal_(config::build_part_mesh(scene_.part)),
      deviation_(scene_.part_deviation, scene_.seed),
      mesh_(real_surface(nominal_, deviation_)),
      index_(mesh_),
      projector_(mesh_, index_) {
  if (projector_origins.empty()) projector_models_.emplace_back(scene_, nominal_);
  for (std::size_t i = 0; i < projector_origins.size(); ++i) projector_models_.emplace_back(scene_, nominal_, projector_origins[i], i);
  const config::ThermalMaterial& m = scene_.material;
  effusivity_ = effusivity(m.conductivity_w_mk, m.diffusivity_mm2_s);

  // Defects sit on the real surface over their nominal point (scene_geometry.hpp),
  // in the tangent frame of the fibres there, as thin layers of their material.
  placed_ = place_defects(scene_, nominal_);
  for (std::size_t i = 0; i < scene_.defects.size(); ++i) {
    const config::PlantedDefect& d = scene_.defects[i];
    Defect defect;
    defect.normal = placed_[i].normal;
    defect.center = placed_[i].real;
    Eigen::Vector3d along = m.fibre_direction_in_part - m.fibre_direction_in_part.dot(defect.normal) * defect.normal;
    if (along.norm() < 1e-6) along = defect.normal.unitOrthogonal();
    defect.along = along.normalized();
    defect.across = defect.normal.cross(defect.along);
    defect.footprint = {d.size_mm / 2, d.shape == config::PlantedDefect::Shape::Square, d.depth_mm};
    defect.reach_mm = LateralContrastMap::geometric_reach_mm(laminate_of(m), m.in_plane_anisotropy, defect.footprint);
    defect.stack = insert_stack(laminate_of(m), insert_of(d.kind), d.depth_mm, config::thickness_mm(d));
    defects_.push_back(defect);
  }

  std::mt19937_64 random(scene_.seed);
  std::normal_distribution<float> normal(0, 1);
  noise_.resize(1u << 20);
  for (float& n : noise_) n = normal(random);

  // The camera's fixed pattern and the lamps' pattern, drawn once per scene.
  const config::SceneCamera& cam = scene_.camera;
  const CameraIntrinsics& ki = cam.true_intrinsics;
  const std::size_t pixels = static_cast<std::size_t>(ki.width_px) * ki.height_px;
  std::mt19937_64 pattern_random(scene_.seed ^ 0x66706eull);
  pixel_gain_.assign(pixels, 1.f);
  pixel_offset_.assign(pixels, 0.f);
  pixel_drift_.assign(pixels, 0.f);
  stuck_.assign(pixels, -1);
  if (cam.fpn_offset_mk > 0 || cam.fpn_gain_pct > 0 || cam.nuc_drift_mk_per_h > 0) {
    const double cpk = cam.counts_per_kelvin;
    for (std::size_t i = 0; i < pixels; ++i) {
      pixel_gain_[i] = static_cast<float>(1 + cam.fpn_gain_pct / 100 * normal(pattern_random));
      pixel_offset_[i] = static_cast<float>(cam.fpn_offset_mk / 1000 * cpk * normal(pattern_random));
      // Half the drift common to the array, half per pixel.
      pixel_drift_[i] = static_cast<float>(cam.nuc_drift_mk_per_h / 1000 * cpk * (0.5 + 0.5 * normal(pattern_random)));
    }
  }
  if (cam.bad_pixels > 0 && pixels > 0) {
    std::uniform_int_distribution<std::size_t> where(0, pixels - 1);
    std::uniform_int_distribution<std::int32_t> count(0, (1 << cam.bits) - 1);
    for (int b = 0; b < cam.bad_pixels; ++b) stuck_[where(pattern_random)] = count(pattern_random);
  }
  lamp_pattern_.assign(pixels, 1.f);
  if (scene_.lamps.pattern_nonuniformity_pct > 0) {
    // Three smooth patches a field wide: cosines of 0.7-2 periods over the image,
    // summed to the asked sigma (each has variance 1/2).
    std::uniform_real_distribution<double> unit(0, 1);
    struct Patch { double ku, kv, phase; };
    std::vector<Patch> patches;
    for (int j = 0; j < 3; ++j) {
      patches.push_back({2 * std::numbers::pi * (0.7 + 1.3 * unit(pattern_random)) / ki.width_px * (unit(pattern_random) < 0.5 ? 1 : -1),
                         2 * std::numbers::pi * (0.7 + 1.3 * unit(pattern_random)) / ki.height_px,
                         2 * std::numbers::pi * unit(pattern_random)});
    }
    const double scale = scene_.lamps.pattern_nonuniformity_pct / 100 * std::sqrt(2.0 / 3.0);
    for (int v = 0; v < ki.height_px; ++v) {
      for (int u = 0; u < ki.width_px; ++u) {
        double sum = 0;
        for (const Patch& p : patches) sum += std::cos(p.ku * u + p.kv * v + p.phase);
        lamp_pattern_[static_cast<std::size_t>(v) * ki.width_px + u] = static_cast<float>(1 + scale * sum);
      }
    }
  }

  const CameraIntrinsics& k = scene_.camera.true_intrinsics;
  rays_.resize(static_cast<std::size_t>(k.width_px) * k.height_px);
  for (int v = 0; v < k.height_px; ++v) {
    for (int u = 0; u < k.width_px; ++u) {
      const auto ray = undistort_pixel(k, Eigen::Vector2d(u, v));
      rays_[static_cast<std::size_t>(v) * k.width_px + u] =
          ray ? ray->cast<float>() : Eigen::Vector2f(std::nanf(""), std::nanf(""));
    }
  }
}

void ThermalScene::set_excitation_frequency(double frequency_hz) {
  const std::lock_guard lock(mutex_);
  frequency_hz_ = frequency_hz;
}

void ThermalScene::set_fixed_camera(const Rigid3d& cam_from_part) {
  const std::lock_guard lock(mutex_);
  fixed_cam_from_part_ = cam_from_part;
}

Rigid3d ThermalScene::camera_pose(Clock::time_point t) const {
  if (sources_.base_from_flange) return (sources_.base_from_flange(t) * true_flange_from_cam_).inverse();
  return fixed_cam_from_part_.value_or(Rigid3d());
}

Rigid3d ThermalScene::true_cam_from_part(Clock::time_point t) const {
  const std::lock_guard lock(mutex_);
  return camera_pose(t);
}

std::optional<Eigen::Vector2d> ThermalScene::true_pixel_of(const Eigen::Vector3d& point_in_part, Clock::time_point t) const {
  const Eigen::Vector3d p = true_cam_from_part(t) * point_in_part;
  if (p.z() <= 0) return std::nullopt;
  const Eigen::Vector2d uv = project(scene_.camera.true_intrinsics, p);
  if (uv.x() < -0.5 || uv.y() < -0.5 || uv.x() > width() - 0.5 || uv.y() > height() - 0.5) return std::nullopt;
  return uv;
}

void ThermalScene::build_field(const Rigid3d& cam_from_part) {
  const auto started = std::chrono::steady_clock::now();
  const CameraIntrinsics& k = scene_.camera.true_intrinsics;
  const std::size_t n = static_cast<std::size_t>(k.width_px) * k.height_px;
  projector_.visible_vertices(ViewCamera{k, cam_from_part});
  const DepthBuffer& depth = projector_.depth_buffer();
  const Rigid3d part_from_cam = cam_from_part.inverse();

  std::vector<Eigen::Vector3f> points(n, Eigen::Vector3f::Constant(std::nanf("")));  // camera frame
  for (std::size_t i = 0; i < n; ++i) {
    const float z = depth.depth[i];
    if (!std::isfinite(z) || !std::isfinite(rays_[i].x())) continue;
    points[i] = Eigen::Vector3f(rays_[i].x() * z, rays_[i].y() * z, z);
  }
  gain_.assign(n, 0.f);
  defect_.assign(n, -1);
  tangent_mm_.assign(n, Eigen::Vector2f::Zero());
  depth_mm_.assign(n, 0.f);
  const config::ThermalMaterial& m = scene_.material;
  const double emissivity = m.emissivity;
  const double cx = (k.width_px - 1) / 2.0, cy = (k.height_px - 1) / 2.0;
  const double corner2 = cx * cx + cy * cy;
  const auto at = [&](int u, int v) -> const Eigen::Vector3f& { return points[static_cast<std::size_t>(v) * k.width_px + u]; };
  for (int v = 0; v < k.height_px; ++v) {
    for (int u = 0; u < k.width_px; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * k.width_px + u;
      const Eigen::Vector3f& p = points[i];
      if (!std::isfinite(p.z())) continue;
      // Surface normal from the neighbouring pixels' points (one-sided at edges).
      const Eigen::Vector3f& l = u > 0 && std::isfinite(at(u - 1, v).z()) ? at(u - 1, v) : p;
      const Eigen::Vector3f& r = u + 1 < k.width_px && std::isfinite(at(u + 1, v).z()) ? at(u + 1, v) : p;
      const Eigen::Vector3f& t = v > 0 && std::isfinite(at(u, v - 1).z()) ? at(u, v - 1) : p;
      const Eigen::Vector3f& b = v + 1 < k.height_px && std::isfinite(at(u, v + 1).z()) ? at(u, v + 1) : p;
      Eigen::Vector3f normal = (r - l).cross(b - t);
      const Eigen::Vector3f sight = p.normalized();
      float cos_incidence = normal.norm() > 0 ? std::abs(normal.normalized().dot(sight)) : 1.f;
      // The lamps sit beside the camera: they light the field along the line of sight,
      // weaker towards the image corners.
      const double r2 = ((u - cx) * (u - cx) + (v - cy) * (v - cy)) / corner2;
      const double pattern = (1 - scene_.lamps.edge_falloff * r2) * lamp_pattern_[i];
      // Absorbed flux per % of lamp power (absorptivity = emissivity), seen with the emissivity.
      gain_[i] = static_cast<float>(emissivity * emissivity * scene_.lamps.irradiance_w_m2 / 100 * cos_incidence * pattern);
      depth_mm_[i] = p.z();

      // Defects: the pixel's place in the tangent frame of the nearest one whose
      // heat reaches it; build_frequency shapes the contrast there by the lateral
      // heat flow (lateral_heat_flow.hpp).
      const Eigen::Vector3d q = part_from_cam * p.cast<double>();
      double nearest_edge = std::numeric_limits<double>::infinity();
      for (std::size_t d = 0; d < defects_.size(); ++d) {
        const Defect& f = defects_[d];
        const Eigen::Vector3d offset = q - f.center;
        if (std::abs(offset.dot(f.normal)) > 5 + f.footprint.depth_mm) continue;  // other side of the part
        const double a = offset.dot(f.along), c = offset.dot(f.across);
        if (std::hypot(a, c) > f.reach_mm) continue;
        const double edge = edge_distance_mm(f.footprint, a, c);
        if (edge < nearest_edge) {
          nearest_edge = edge;
          defect_[i] = static_cast<std::int16_t>(d);
          tangent_mm_[i] = Eigen::Vector2f(static_cast<float>(a), static_cast<float>(c));
        }
      }
    }
  }
  std::vector<bool> seen(defects_.size(), false);
  for (const std::int16_t d : defect_) {
    if (d >= 0) seen[static_cast<std::size_t>(d)] = true;
  }
  field_defects_.clear();
  for (std::size_t d = 0; d < seen.size(); ++d) {
    if (seen[d]) field_defects_.push_back(d);
  }
  field_pose_ = cam_from_part;
  built_frequency_hz_ = -1;
  ++stats_.field_builds;
  stats_.last_build_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - started).count();
}

void ThermalScene::build_frequency() {
  const std::size_t n = gain_.size();
  re_.assign(n, 0.f);
  im_.assign(n, 0.f);
  built_frequency_hz_ = frequency_hz_;
  ++stats_.frequency_builds;
  if (frequency_hz_ <= 0) return;
  const std::complex<double> sound = layered_surface_response(sound_stack(laminate_of(scene_.material)), frequency_hz_);
  std::vector<std::complex<double>> flawed;
  std::vector<const LateralContrastMap*> lateral(defects_.size(), nullptr);
  for (const Defect& d : defects_) flawed.push_back(layered_surface_response(d.stack, frequency_hz_));
  for (std::size_t i = 0; i < n; ++i) {
    if (gain_[i] == 0) continue;
    std::complex<double> z = sound;
    if (defect_[i] >= 0) {
      const auto d = static_cast<std::size_t>(defect_[i]);
      if (lateral[d] == nullptr) lateral[d] = &lateral_map(d, frequency_hz_);
      z += lateral[d]->at(tangent_mm_[i].x(), tangent_mm_[i].y()) * (flawed[d] - sound);
    }
    const std::complex<double> h = static_cast<double>(gain_[i]) * z;
    re_[i] = static_cast<float>(h.real());
    im_[i] = static_cast<float>(h.imag());
  }
}

const LateralContrastMap& ThermalScene::lateral_map(std::size_t defect, double frequency_hz) {
  // Per defect and frequency, for the scene's life: a map is a few FFTs of a few
  // hundred cells a side, and a job returns to its frequencies every field. A map
  // never moves once made (std::map), so the reference outlives the lock.
  const std::lock_guard lock(lateral_mutex_);
  return lateral_maps_
      .try_emplace({defect, frequency_hz}, laminate_of(scene_.material), scene_.material.in_plane_anisotropy,
                   defects_[defect].footprint, frequency_hz)
      .first->second;
}

void ThermalScene::build_field_if_moved(const Rigid3d& cam_from_part) {
  // A new field when the camera moved by more than a tenth of a pixel's footprint
  // (20 um and 2e-5 rad are 0.07 and 0.04 px at 550 mm): the robot's thermal drift
  // (about 12 um over a field) must not rebuild the geometry mid-lock-in, which
  // would stall the camera's frames for the 40 ms a build takes.
  if (!field_pose_ || (field_pose_->translation() - cam_from_part.translation()).norm() > kRebuildTranslationMm ||
      rotation_angle_between(*field_pose_, cam_from_part) > kRebuildRotationRad) {
    build_field(cam_from_part);
    field_key_ = hash_pose(cam_from_part, scene_.seed);
  }
}

void ThermalScene::prepare_lateral_maps(Clock::time_point t) {
  std::vector<std::size_t> defects;
  double frequency = 0;
  {
    const std::lock_guard lock(mutex_);
    build_field_if_moved(camera_pose(t));
    if (built_frequency_hz_ == frequency_hz_) return;  // this frame builds no responses
    defects = field_defects_;
    frequency = frequency_hz_;
  }
  // Outside the scene's lock: the event loop sets the frequency through it
  // (SceneLamps) and must not wait for maps to be made.
  if (frequency <= 0) return;
  for (const std::size_t d : defects) lateral_map(d, frequency);
}

void ThermalScene::update_lamps(Clock::time_point t, double power_pct) {
  const bool on = power_pct > kLampOnPct;
  const bool was_on = !warm_.empty() && warm_.back().off == warm_.back().on;
  if (on && !was_on) {
    warm_.push_back({t, t, power_pct, 1});
    if (warm_.size() > 256) warm_.erase(warm_.begin());
  } else if (on) {
    WarmInterval& w = warm_.back();
    ++w.samples;
    const double since_on = seconds_between(w.on, t);
    if (frequency_hz_ > 0 && since_on > 0 && sources_.lamp_power_pct) {
      // The mean over the last period (or since the lamps came on): a running mean
      // of the samples would swing at the excitation frequency and leak into it.
      const double span = std::min(since_on, 1 / frequency_hz_);
      constexpr int kSamples = 32;
      double sum = 0;
      for (int k = 0; k < kSamples; ++k) {
        const double back = span * (k + 0.5) / kSamples;
        sum += sources_.lamp_power_pct(t - std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(back)));
      }
      w.mean_pct = sum / kSamples;
    } else {
      w.mean_pct += (power_pct - w.mean_pct) / static_cast<double>(w.samples);
    }
  } else if (was_on) {
    warm_.back().off = t;
    if (warm_.back().off == warm_.back().on) warm_.back().off += Clock::duration(1);
  }
}

double ThermalScene::warm_up(Clock::time_point t) const {
  // Superposition: each lamp-on interval adds a constant-flux rise that a negative
  // flux from its end cancels: sqrt(t - on) - sqrt(t - off).
  double w = 0;
  for (const WarmInterval& i : warm_) {
    const double since_on = std::max(0.0, seconds_between(i.on, t));
    const double since_off = i.off == i.on ? 0 : std::max(0.0, seconds_between(i.off, t));
    w += i.mean_pct * (std::sqrt(since_on) - std::sqrt(since_off));
  }
  return w;
}

void ThermalScene::render(Clock::time_point t, std::uint16_t* pixels, int width, int height, std::size_t stride_px) {
  const auto started = std::chrono::steady_clock::now();
  const double power = sources_.lamp_power_pct ? sources_.lamp_power_pct(t) : 0;
  std::vector<LitMark> marks = sources_.lit_marks ? sources_.lit_marks() : std::vector<LitMark>{};
  if (sources_.lit_polylines) {
    const std::vector<LitMark> lines = line_marks(sources_.lit_polylines());
    marks.insert(marks.end(), lines.begin(), lines.end());
  }

  prepare_lateral_maps(t);
  const std::lock_guard lock(mutex_);
  if (!start_) start_ = t;
  const Rigid3d cam_from_part = camera_pose(t);
  build_field_if_moved(cam_from_part);
  if (built_frequency_hz_ != frequency_hz_) build_frequency();
  update_lamps(t, power);

  // The lamps' power phasor at t: the swing about the run's mean and the swing a
  // quarter period earlier, c = P(t) + i P(t - T/4), so Re{H c} is the response.
  double c_re = 0, c_im = 0;
  const bool lamps_on = !warm_.empty() && warm_.back().off == warm_.back().on;
  if (frequency_hz_ > 0 && lamps_on && sources_.lamp_power_pct) {
    const double mean = warm_.back().mean_pct;
    const auto quarter = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(0.25 / frequency_hz_));
    c_re = power - mean;
    c_im = sources_.lamp_power_pct(t - quarter) - mean;
  }
  const double dc = warm_up(t) * 2 / (effusivity_ * std::sqrt(std::numbers::pi));

  const std::vector<ImageSpot> spots = image_spots(t, cam_from_part, marks);
  const CameraIntrinsics& k = scene_.camera.true_intrinsics;
  const double netd_k = scene_.camera.netd_mk / 1000;
  const double cpk = scene_.camera.counts_per_kelvin;
  const double max_count = std::ldexp(1.0, scene_.camera.bits) - 1;
  const double hours = hours_since_start(t);
  const double lamp_drift = 1 + scene_.lamps.drift_pct_per_h / 100 * hours;
  const std::size_t mask = noise_.size() - 1;
  // The n-th frame seen from a pose draws the same noise in every run of the scene;
  // a pose seen again (a rebuild for drift, back across a cell's edge) continues
  // its count, so no two frames of a run share their noise.
  const std::uint64_t nth = frames_per_pose_[field_key_]++;
  std::size_t noise_at = static_cast<std::size_t>(((field_key_ ^ (nth * 0xD1B54A32D192ED03ull)) * 0x9E3779B97F4A7C15ull) >> 20) & mask;
  const int kw = k.width_px;
  // The fixed pattern's per-pixel work only where the scene has one: the camera
  // thread renders every frame, and a sanitizer build is slow enough already.
  const bool fixed_pattern = scene_.camera.fpn_offset_mk > 0 || scene_.camera.fpn_gain_pct > 0 ||
                             scene_.camera.nuc_drift_mk_per_h > 0 || scene_.camera.bad_pixels > 0;
  for (int v = 0; v < height; ++v) {
    std::uint16_t* row = pixels + static_cast<std::size_t>(v) * stride_px;
    for (int u = 0; u < width; ++u) {
      double kelvin = 0;  // above ambient, apparent
      double gain = 1, offset = 0;
      std::int32_t stuck = -1;
      if (u < kw && v < k.height_px) {
        const std::size_t i = static_cast<std::size_t>(v) * kw + u;
        kelvin = lamp_drift * (gain_[i] * dc + re_[i] * c_re - im_[i] * c_im);
        if (fixed_pattern) {
          gain = pixel_gain_[i];
          offset = pixel_offset_[i] + pixel_drift_[i] * hours;
          stuck = stuck_[i];
        }
      }
      kelvin += netd_k * noise_[noise_at];
      noise_at = (noise_at + 1) & mask;
      const double counts = stuck >= 0 ? stuck : std::clamp(std::round(kAmbientCounts + gain * kelvin * cpk + offset), 0.0, max_count);
      row[u] = static_cast<std::uint16_t>(counts);
    }
  }
  add_spots(spots, pixels, width, height, stride_px);
  ++stats_.frames;
  stats_.last_frame_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - started).count();
}

LayerImages ThermalScene::lockin_images(const Rigid3d& cam_from_part, double frequency_hz, double swing_pct, int frames,
                                        std::uint64_t seed) {
  if (!(frequency_hz > 0) || frames < 1) throw Error("lock-in images need a frequency above 0 and a frame");
  {
    const std::lock_guard lock(mutex_);
    if (sources_.base_from_flange) throw Error("lock-in images are for a scene without a robot");
    fixed_cam_from_part_ = cam_from_part;
    frequency_hz_ = frequency_hz;
  }
  prepare_lateral_maps(Clock::time_point{});  // the maps outside the scene's lock, as a frame makes them
  const std::lock_guard lock(mutex_);
  build_field_if_moved(cam_from_part);
  if (built_frequency_hz_ != frequency_hz_) build_frequency();

  const CameraIntrinsics& k = scene_.camera.true_intrinsics;
  const double omega = 2 * std::numbers::pi * frequency_hz;
  const double lag = std::atan(omega * scene_.lamps.time_constant_s);
  const double swing = swing_pct / std::sqrt(1 + std::pow(omega * scene_.lamps.time_constant_s, 2));
  const double cpk = scene_.camera.counts_per_kelvin;
  // The frame noise in counts: the NETD and the rounding to whole counts (1 / sqrt 12).
  const double frame_sigma = std::hypot(scene_.camera.netd_mk / 1000 * cpk, 1 / std::sqrt(12.0));
  std::normal_distribution<float> noise(0, static_cast<float>(frame_sigma * std::sqrt(2.0 / frames)));
  std::mt19937_64 random(seed);
  LayerImages images;
  images.frequency_hz = frequency_hz;
  images.amplitude.create(k.height_px, k.width_px, CV_32FC1);
  images.phase.create(k.height_px, k.width_px, CV_32FC1);
  for (int v = 0; v < k.height_px; ++v) {
    auto* amplitude = images.amplitude.ptr<float>(v);
    auto* phase = images.phase.ptr<float>(v);
    for (int u = 0; u < k.width_px; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * k.width_px + u;
      if (stuck_[i] >= 0) {
        amplitude[u] = 0;
        phase[u] = 0;
        continue;
      }
      // T = Re{Z e^{i w t}}: a lag phi = -arg Z.
      const std::complex<double> z =
          swing * cpk * pixel_gain_[i] * std::complex<double>(re_[i], im_[i]) * std::polar(1.0, -lag) +
          std::complex<double>(noise(random), noise(random));
      amplitude[u] = static_cast<float>(std::abs(z));
      phase[u] = static_cast<float>(wrap_phase(-std::arg(z)));
    }
  }
  ++stats_.frames;
  return images;
}

// Marks: a Gaussian heat spot where the projector truly lights the point, its
// footprint mapped into the image through the local projection's Jacobian.
std::vector<ThermalScene::ImageSpot> ThermalScene::image_spots(Clock::time_point t, const Rigid3d& cam_from_part,
                                                               const std::vector<LitMark>& marks) const {
  std::vector<ImageSpot> spots;
  const CameraIntrinsics& k = scene_.camera.true_intrinsics;
  for (const LitMark& mark : marks) {
    // The dwell in real time: a scaled clock speeds up the lock-in periods, not the
    // projector's and camera's handshakes, which keep their real pace; a spot lit
    // and grabbed in 100 ms of real time is heated as a cell's would be, not for
    // the seconds of scaled time those 100 ms stand for.
    const double dwell = mark.lit_at == Clock::time_point{}
                             ? 1e3
                             : std::chrono::duration<double>(clock_.real_wait(std::max(Clock::duration{0}, t - mark.lit_at))).count();
    const MarkSpot spot = mark_spot(mark, dwell);
    const Eigen::Vector3d p = cam_from_part * spot.point;
    if (p.z() <= 0) continue;
    const Eigen::Vector2d uv = project(k, p);
    Eigen::Matrix2d jacobian;  // px per mm along t1, t2
    jacobian.col(0) = project(k, cam_from_part * (spot.point + spot.t1)) - uv;
    jacobian.col(1) = project(k, cam_from_part * (spot.point + spot.t2)) - uv;
    // A pixel's own extent (its integration) keeps a spot at least 0.7 px wide.
    const Eigen::Matrix2d covariance = jacobian * spot.covariance_mm2 * jacobian.transpose() + 0.49 * Eigen::Matrix2d::Identity();
    spots.push_back({uv.x(), uv.y(), covariance.inverse(), spot.rise_k * scene_.camera.counts_per_kelvin});
  }
  return spots;
}

// The marks' heat on the rendered frame, saturating at the detector's range; a
// stuck pixel stays stuck.
void ThermalScene::add_spots(const std::vector<ImageSpot>& spots, std::uint16_t* pixels, int width, int height,
                             std::size_t stride_px) const {
  const CameraIntrinsics& k = scene_.camera.true_intrinsics;
  const int kw = k.width_px;
  const double max_count = std::ldexp(1.0, scene_.camera.bits) - 1;
  for (const ImageSpot& s : spots) {
    // 3 sigma of the wider axis: the covariance's largest eigenvalue is 1 / the
    // inverse's smallest.
    const double widest = 1 / std::max(1e-9, Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(s.inverse_px2).eigenvalues()(0));
    const double reach = 3 * std::sqrt(widest);
    const int u0 = std::max(0, static_cast<int>(std::floor(s.u - reach))), u1 = std::min(width - 1, static_cast<int>(std::ceil(s.u + reach)));
    const int v0 = std::max(0, static_cast<int>(std::floor(s.v - reach))), v1 = std::min(height - 1, static_cast<int>(std::ceil(s.v + reach)));
    for (int v = v0; v <= v1; ++v) {
      for (int u = u0; u <= u1; ++u) {
        const Eigen::Vector2d d(u - s.u, v - s.v);
        const double add = s.rise_counts * std::exp(-0.5 * d.dot(s.inverse_px2 * d));
        std::uint16_t& px = pixels[static_cast<std::size_t>(v) * stride_px + u];
        if (u < kw && v < k.height_px && stuck_[static_cast<std::size_t>(v) * kw + u] >= 0) continue;
        px = static_cast<std::uint16_t>(std::min(max_count, px + std::round(add)));
      }
    }
  }
}

double ThermalScene::hours_since_start(Clock::time_point t) const {
  return start_ ? std::max(0.0, seconds_between(*start_, t) / 3600) : 0;
}

SurfacePoint ThermalScene::nominal_surface_near(const Eigen::Vector3d& p) const {
  const std::lock_guard lock(surface_mutex_);
  for (const auto& [commanded, surface] : surface_cache_) {
    if ((commanded - p).squaredNorm() < 1e-12) return surface;
  }
  const SurfacePoint surface = nearest_surface_point(nominal_, p);
  // A job lights a few hundred points; the cache keeps the last thousand.
  if (surface_cache_.size() >= 1024) surface_cache_.erase(surface_cache_.begin());
  surface_cache_.emplace_back(p, surface);
  return surface;
}

bool ThermalScene::marks_leave_command() const {
  const config::SceneProjector& pr = scene_.projector;
  return pr.pose_error || pr.pointing_jitter_mm > 0 || !deviation_.none();
}

const ProjectorModel& ThermalScene::projector_model(std::size_t projector) const {
  return projector_models_[std::min(projector, projector_models_.size() - 1)];
}

Eigen::Vector3d ThermalScene::true_mark_point(const Eigen::Vector3d& commanded, std::size_t projector) const {
  if (!marks_leave_command()) return commanded;
  const SurfacePoint surface = nominal_surface_near(commanded);
  return hit_real_surface(projector_model(projector).beam_to(commanded), surface.point, surface.normal, deviation_).point;
}

ThermalScene::MarkSpot ThermalScene::mark_spot(const LitMark& mark, double dwell) const {
  const config::SceneProjector& pr = scene_.projector;
  const config::ThermalMaterial& m = scene_.material;
  MarkSpot spot;
  const SurfacePoint surface = nominal_surface_near(mark.point_in_part);
  const ProjectorModel::Beam beam = projector_model(mark.projector).beam_to(mark.point_in_part);
  spot.point = marks_leave_command() ? hit_real_surface(beam, surface.point, surface.normal, deviation_).point
                                     : mark.point_in_part;
  // The tangent basis: t1 along the fibres, t2 across them.
  const Eigen::Vector3d n = surface.normal;
  Eigen::Vector3d fibre = m.fibre_direction_in_part - m.fibre_direction_in_part.dot(n) * n;
  if (fibre.norm() < 1e-6) fibre = n.unitOrthogonal();
  spot.t1 = fibre.normalized();
  spot.t2 = n.cross(spot.t1);
  const Eigen::Matrix2d fibres = Eigen::Vector2d(std::sqrt(m.in_plane_anisotropy), 1).asDiagonal();
  if (pr.laser_power_mw <= 0) {
    // The fixed heating: a spot of the mark's size, sqrt(anisotropy) times the
    // variance along the fibres (the diffusion length grows with sqrt(alpha)).
    spot.rise_k = pr.spot_delta_k;
    spot.covariance_mm2 = std::pow(mark.size_mm / 2, 2) * fibres;
    // A line's stretches overlap: a ridge of Gaussians of sigma s spaced d apart is
    // sqrt(2 pi) s / d times one of them, so each gets that fraction of the mark's rise.
    if (mark.line_spacing_mm > 0) {
      spot.rise_k *= std::min(1.0, mark.line_spacing_mm / (std::sqrt(2 * std::numbers::pi) * mark.size_mm / 2));
    }
    return spot;
  }
  // Heating by the absorbed power over the dwell: the scanned figure and the beam
  // as one Gaussian source of sigma s (a 1/e^2 diameter is 4 sigma), stretched by
  // 1 / cos along the beam's trace on an inclined surface. Centre rise of a
  // semi-infinite body under a Gaussian source switched on t ago (integrating the
  // instantaneous Gaussian source over the dwell; Carslaw and Jaeger 10.4):
  //   dT = P / (sqrt(2) pi^(3/2) k s) * atan(sqrt(2 alpha t) / s).
  const double cos_incidence = std::max(0.1, std::abs(beam.direction.dot(n)));
  const double s = std::hypot(mark.size_mm / 4, pr.beam_diameter_mm / 4);
  const double s_stretched = s / cos_incidence;
  const double s_mean = std::sqrt(s * s_stretched) * 1e-3;  // m
  const double absorbed_w = pr.laser_power_mw * 1e-3 * m.emissivity * mark.power_share;
  const double rise = absorbed_w / (std::numbers::sqrt2 * std::pow(std::numbers::pi, 1.5) * m.conductivity_w_mk * s_mean) *
                      std::atan(std::sqrt(2 * m.diffusivity_mm2_s * 1e-6 * dwell) / s_mean);
  spot.rise_k = rise * m.emissivity;  // seen through the emissivity
  // The footprint: the source's shape plus the heat's spread over the dwell,
  // faster along the fibres. Carslaw and Jaeger's spread is s^2 + 2 alpha tau for
  // heat released tau ago; the mean over the dwell, alpha t, stands for it.
  const Eigen::Vector3d trace = beam.direction - beam.direction.dot(n) * n;
  Eigen::Matrix2d source = Eigen::Matrix2d::Identity() * s * s;
  if (trace.norm() > 1e-6) {
    const Eigen::Vector2d b(trace.normalized().dot(spot.t1), trace.normalized().dot(spot.t2));
    source += (s_stretched * s_stretched - s * s) * b * b.transpose();
  }
  spot.covariance_mm2 = source + m.diffusivity_mm2_s * std::min(dwell, 10.0) * fibres;
  return spot;
}

std::vector<LitMark> ThermalScene::line_marks(const std::vector<LitPolyline>& lines) const {
  const double beam = scene_.projector.beam_diameter_mm;
  // Each projector scans its own figures with its own laser.
  std::vector<double> total(projector_models_.size(), 0.0);
  for (const LitPolyline& line : lines) {
    for (std::size_t i = 1; i < line.points_in_part.size(); ++i) {
      total[std::min(line.projector, total.size() - 1)] += (line.points_in_part[i] - line.points_in_part[i - 1]).norm();
    }
  }
  // The fixed heating's mark is the beam's size; heated by power, the beam alone.
  const double size = scene_.projector.laser_power_mw > 0 ? 0 : beam;
  std::vector<LitMark> out;
  for (const LitPolyline& line : lines) {
    const double of_laser = total[std::min(line.projector, total.size() - 1)];
    if (of_laser <= 0) continue;
    // A beam's radius apart, and no more than 1000 stretches a frame per laser:
    // the outlines of a dozen defects, each a few hundred mm round.
    const double spacing = std::max(beam / 2, of_laser / 1000);
    for (std::size_t i = 1; i < line.points_in_part.size(); ++i) {
      const Eigen::Vector3d a = line.points_in_part[i - 1], b = line.points_in_part[i];
      const int n = std::max(1, static_cast<int>(std::ceil((b - a).norm() / spacing)));
      const double step = (b - a).norm() / n;
      for (int k = 0; k < n; ++k) {
        out.push_back({a + (b - a) * (static_cast<double>(k) / n), size, line.lit_at, step / of_laser, step, line.projector});
      }
    }
  }
  return out;
}

double ThermalScene::spot_rise_k(const Eigen::Vector3d& commanded, double size_mm, double dwell_s) const {
  return mark_spot(LitMark{commanded, size_mm, {}}, dwell_s).rise_k;
}

SceneStatistics ThermalScene::statistics() const {
  const std::lock_guard lock(mutex_);
  return stats_;
}

}  // namespace thermocell::sim
