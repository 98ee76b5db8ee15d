#include "sim/scene/thermal_scene.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include "config/part_mesh.hpp"
#include "reconstruction/camera.hpp"
#include "reconstruction/thermal.hpp"

namespace thermocell::sim {
namespace {

constexpr double kLampOnPct = 0.5;  // radiated power above this counts as "lamps on" for the warm-up

// Effusivities of what lies behind an interface (W s^0.5 / m^2 K), from handbook
// conductivities and diffusivities: air 0.026 W/mK, 22 mm^2/s; PTFE 0.25, 0.124;
// aluminium 237, 97.
double effusivity_of(config::PlantedDefect::Kind kind) {
  switch (kind) {
    case config::PlantedDefect::Kind::AirGap: return effusivity(0.026, 22);
    case config::PlantedDefect::Kind::PtfeFilm: return effusivity(0.25, 0.124);
    case config::PlantedDefect::Kind::AluminiumFoil: return effusivity(237, 97);
  }
  return effusivity(0.026, 22);
}

double seconds_between(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

}  // namespace

ThermalScene::ThermalScene(config::SceneConfig scene, const Rigid3d& calibrated_flange_from_cam, SceneSources sources,
                           const Clock& clock)
    : scene_(std::move(scene)),
      true_flange_from_cam_(calibrated_flange_from_cam * scene_.camera.calibration_error),
      sources_(std::move(sources)),
      clock_(clock),
      mesh_(config::build_part_mesh(scene_.part)),
      index_(mesh_),
      projector_(mesh_, index_) {
  const config::ThermalMaterial& m = scene_.material;
  effusivity_ = effusivity(m.conductivity_w_mk, m.diffusivity_mm2_s);
  back_reflection_ = thermal_reflection(effusivity_, effusivity_of(config::PlantedDefect::Kind::AirGap));

  // Defects sit on the nearest surface point, in the tangent frame of the fibres there.
  for (const config::PlantedDefect& d : scene_.defects) {
    std::size_t nearest = 0;
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < mesh_.vertices.size(); ++i) {
      const double dist = (mesh_.vertices[i].cast<double>() - d.center_in_part).squaredNorm();
      if (dist < best) {
        best = dist;
        nearest = i;
      }
    }
    Defect defect;
    defect.normal = mesh_.normals[nearest].cast<double>().normalized();
    // The nearest vertex's tangent plane stands for the surface there (off by
    // spacing^2 / 2R on a curved part, micrometres for the shipped parts).
    const Eigen::Vector3d vertex = mesh_.vertices[nearest].cast<double>();
    defect.center = d.center_in_part - (d.center_in_part - vertex).dot(defect.normal) * defect.normal;
    Eigen::Vector3d along = m.fibre_direction_in_part - m.fibre_direction_in_part.dot(defect.normal) * defect.normal;
    if (along.norm() < 1e-6) along = defect.normal.unitOrthogonal();
    defect.along = along.normalized();
    defect.across = defect.normal.cross(defect.along);
    defect.half_size_mm = d.size_mm / 2;
    defect.depth_mm = d.depth_mm;
    defect.reflection = thermal_reflection(effusivity_, effusivity_of(d.kind));
    defect.square = d.shape == config::PlantedDefect::Shape::Square;
    defects_.push_back(defect);
  }

  std::mt19937_64 random(scene_.seed);
  std::normal_distribution<float> normal(0, 1);
  noise_.resize(1u << 20);
  for (float& n : noise_) n = normal(random);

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
  weight_.assign(n, 0.f);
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
      const double pattern = 1 - scene_.lamps.edge_falloff * r2;
      // Absorbed flux per % of lamp power (absorptivity = emissivity), seen with the emissivity.
      gain_[i] = static_cast<float>(emissivity * emissivity * scene_.lamps.irradiance_w_m2 / 100 * cos_incidence * pattern);
      depth_mm_[i] = p.z();

      // Defects: the footprint's edge blurs over about the depth, sqrt(anisotropy)
      // times more along the fibres (faster lateral diffusion); small deep defects
      // show less of their one-dimensional contrast.
      const Eigen::Vector3d q = part_from_cam * p.cast<double>();
      for (std::size_t d = 0; d < defects_.size(); ++d) {
        const Defect& f = defects_[d];
        const Eigen::Vector3d offset = q - f.center;
        if (std::abs(offset.dot(f.normal)) > 5 + f.depth_mm) continue;  // other side of the part
        const double a = offset.dot(f.along), c = offset.dot(f.across);
        const double rho = f.square ? std::max(std::abs(a), std::abs(c)) - f.half_size_mm : std::hypot(a, c) - f.half_size_mm;
        if (rho > 6 * std::max(f.depth_mm, 0.3) * std::sqrt(m.in_plane_anisotropy)) continue;
        const double radial2 = a * a + c * c;
        const double stretch = radial2 > 0 ? std::sqrt((a * a * m.in_plane_anisotropy + c * c) / radial2) : 1;
        const double blur = std::max(f.depth_mm, 0.3) * stretch;
        const double size_factor = 1 - std::exp(-std::pow(f.half_size_mm / f.depth_mm, 2));
        const double w = 0.5 * std::erfc(rho / (blur * std::numbers::sqrt2)) * size_factor;
        if (w > weight_[i]) {
          weight_[i] = static_cast<float>(w);
          defect_[i] = static_cast<std::int16_t>(d);
        }
      }
    }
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
  const config::ThermalMaterial& m = scene_.material;
  const std::complex<double> sound = thermal_wave_surface_response(m.conductivity_w_mk, m.diffusivity_mm2_s, frequency_hz_,
                                                                   m.thickness_mm, back_reflection_);
  std::vector<std::complex<double>> flawed;
  for (const Defect& d : defects_) {
    flawed.push_back(thermal_wave_surface_response(m.conductivity_w_mk, m.diffusivity_mm2_s, frequency_hz_, d.depth_mm,
                                                   d.reflection));
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (gain_[i] == 0) continue;
    std::complex<double> z = sound;
    if (defect_[i] >= 0) z += static_cast<double>(weight_[i]) * (flawed[static_cast<std::size_t>(defect_[i])] - sound);
    const std::complex<double> h = static_cast<double>(gain_[i]) * z;
    re_[i] = static_cast<float>(h.real());
    im_[i] = static_cast<float>(h.imag());
  }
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

  const std::lock_guard lock(mutex_);
  const Rigid3d cam_from_part = camera_pose(t);
  // A new field when the camera moved by more than a tenth of a pixel's footprint
  // (20 um and 2e-5 rad are 0.07 and 0.04 px at 550 mm): the robot's thermal drift
  // (about 12 um over a field) must not rebuild the geometry mid-lock-in, which
  // would stall the camera's frames for the 40 ms a build takes.
  if (!field_pose_ || (field_pose_->translation() - cam_from_part.translation()).norm() > kRebuildTranslationMm ||
      rotation_angle_between(*field_pose_, cam_from_part) > kRebuildRotationRad) {
    build_field(cam_from_part);
  }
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

  // Marks: a Gaussian heat spot of the mark's size where its point projects,
  // elongated along the fibres (faster lateral diffusion: the spot's width grows
  // with the diffusion length, sqrt(alpha), so by anisotropy^(1/4)).
  struct Spot {
    double u, v, sigma_px;
    Eigen::Vector2d along;  // unit, the fibres' direction in the image
    double sigma_along_px;
  };
  std::vector<Spot> spots;
  const CameraIntrinsics& k = scene_.camera.true_intrinsics;
  const Eigen::Vector3d fibre = scene_.material.fibre_direction_in_part.normalized();
  for (const LitMark& mark : marks) {
    const Eigen::Vector3d p = cam_from_part * mark.point_in_part;
    if (p.z() <= 0) continue;
    const Eigen::Vector2d uv = project(k, p);
    const Eigen::Vector2d next = project(k, cam_from_part * (mark.point_in_part + fibre));
    Eigen::Vector2d along = next - uv;
    along = along.norm() > 1e-9 ? along.normalized() : Eigen::Vector2d::UnitX();
    const double mm_per_px = p.z() / k.fx;
    const double sigma = std::max(0.7, mark.size_mm / 2 / mm_per_px);
    spots.push_back({uv.x(), uv.y(), sigma, along, sigma * std::pow(scene_.material.in_plane_anisotropy, 0.25)});
  }

  const double netd_k = scene_.camera.netd_mk / 1000;
  const double cpk = scene_.camera.counts_per_kelvin;
  const double max_count = std::ldexp(1.0, scene_.camera.bits) - 1;
  const std::size_t mask = noise_.size() - 1;
  std::size_t noise_at = static_cast<std::size_t>((frame_counter_++ * 0x9E3779B97F4A7C15ull) >> 20) & mask;
  const int kw = k.width_px;
  for (int v = 0; v < height; ++v) {
    std::uint16_t* row = pixels + static_cast<std::size_t>(v) * stride_px;
    for (int u = 0; u < width; ++u) {
      double kelvin = 0;  // above ambient, apparent
      if (u < kw && v < k.height_px) {
        const std::size_t i = static_cast<std::size_t>(v) * kw + u;
        kelvin = gain_[i] * dc + re_[i] * c_re - im_[i] * c_im;
      }
      kelvin += netd_k * noise_[noise_at];
      noise_at = (noise_at + 1) & mask;
      const double counts = std::clamp(std::round(kAmbientCounts + kelvin * cpk), 0.0, max_count);
      row[u] = static_cast<std::uint16_t>(counts);
    }
  }
  for (const Spot& s : spots) {
    const double reach = 3 * std::max(s.sigma_px, s.sigma_along_px);
    const int u0 = std::max(0, static_cast<int>(std::floor(s.u - reach))), u1 = std::min(width - 1, static_cast<int>(std::ceil(s.u + reach)));
    const int v0 = std::max(0, static_cast<int>(std::floor(s.v - reach))), v1 = std::min(height - 1, static_cast<int>(std::ceil(s.v + reach)));
    for (int v = v0; v <= v1; ++v) {
      for (int u = u0; u <= u1; ++u) {
        const double du = u - s.u, dv = v - s.v;
        const double a = du * s.along.x() + dv * s.along.y(), c = -du * s.along.y() + dv * s.along.x();
        const double e = a * a / (s.sigma_along_px * s.sigma_along_px) + c * c / (s.sigma_px * s.sigma_px);
        const double add = scene_.projector.spot_delta_k * std::exp(-e / 2) * cpk;
        std::uint16_t& px = pixels[static_cast<std::size_t>(v) * stride_px + u];
        px = static_cast<std::uint16_t>(std::min(max_count, px + std::round(add)));
      }
    }
  }
  ++stats_.frames;
  stats_.last_frame_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - started).count();
}

std::complex<double> ThermalScene::pixel_response(int u, int v) const {
  const std::lock_guard lock(mutex_);
  if (re_.empty() || u < 0 || v < 0 || u >= width() || v >= height()) return {};
  const std::size_t i = static_cast<std::size_t>(v) * width() + u;
  return {re_[i], im_[i]};
}

std::optional<std::pair<std::size_t, double>> ThermalScene::defect_at_pixel(int u, int v) const {
  const std::lock_guard lock(mutex_);
  if (defect_.empty() || u < 0 || v < 0 || u >= width() || v >= height()) return std::nullopt;
  const std::size_t i = static_cast<std::size_t>(v) * width() + u;
  if (defect_[i] < 0) return std::nullopt;
  return std::make_pair(static_cast<std::size_t>(defect_[i]), static_cast<double>(weight_[i]));
}

SceneStatistics ThermalScene::statistics() const {
  const std::lock_guard lock(mutex_);
  return stats_;
}

}  // namespace thermocell::sim
