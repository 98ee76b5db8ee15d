#include "sim/scene/scene_geometry.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>

namespace thermocell::sim {
namespace {

// SplitMix64 (Steele, Lea, Flood 2014): a seed per commanded point.
std::uint64_t mix(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

std::uint64_t point_seed(const Eigen::Vector3d& p, std::uint64_t seed) {
  std::uint64_t h = mix(seed);
  for (int i = 0; i < 3; ++i) h = mix(h ^ static_cast<std::uint64_t>(std::llround(p[i] * 1000)));
  return h;
}

}  // namespace

SurfaceDeviation::SurfaceDeviation(const config::PartDeviation& deviation, std::uint64_t seed)
    : amplitude_(deviation.amplitude_mm) {
  if (amplitude_ == 0) return;
  std::mt19937_64 random(seed ^ 0x7061727464657669ull);
  std::uniform_real_distribution<double> unit(-1, 1), phase(0, 2 * std::numbers::pi);
  for (int i = 0; i < 4; ++i) {
    Eigen::Vector3d d(unit(random), unit(random), 0.3 * unit(random));
    if (d.norm() < 1e-6) d = Eigen::Vector3d::UnitX();
    // Wavelengths from the scene's to twice it: no component finer than asked.
    const double wavelength = deviation.length_mm * (1 + 0.5 * (1 + unit(random)));
    waves_.push_back(d.normalized() * (2 * std::numbers::pi / wavelength));
    phases_.push_back(phase(random));
  }
}

double SurfaceDeviation::at(const Eigen::Vector3d& p) const {
  if (amplitude_ == 0) return 0;
  double sum = 0;
  for (std::size_t i = 0; i < waves_.size(); ++i) sum += std::sin(waves_[i].dot(p) + phases_[i]);
  return amplitude_ * sum / static_cast<double>(waves_.size());  // |sum| <= 4: the peak is the amplitude
}

Mesh real_surface(const Mesh& nominal, const SurfaceDeviation& deviation) {
  Mesh real = nominal;
  if (deviation.none()) return real;
  for (std::size_t i = 0; i < real.vertices.size(); ++i) {
    const Eigen::Vector3d v = nominal.vertices[i].cast<double>();
    real.vertices[i] = (v + deviation.at(v) * nominal.normals[i].cast<double>().normalized()).cast<float>();
  }
  return real;
}

SurfacePoint nearest_surface_point(const Mesh& nominal, const Eigen::Vector3d& p) {
  SurfacePoint surface{p, Eigen::Vector3d::UnitZ()};
  if (nominal.vertices.empty()) return surface;
  std::size_t nearest = 0;
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < nominal.vertices.size(); ++i) {
    const double dist = (nominal.vertices[i].cast<double>() - p).squaredNorm();
    if (dist < best) {
      best = dist;
      nearest = i;
    }
  }
  surface.normal = nominal.normals[nearest].cast<double>().normalized();
  const Eigen::Vector3d vertex = nominal.vertices[nearest].cast<double>();
  surface.point = p - (p - vertex).dot(surface.normal) * surface.normal;
  return surface;
}

std::vector<PlacedDefect> place_defects(const config::SceneConfig& scene, const Mesh& nominal) {
  const SurfaceDeviation deviation(scene.part_deviation, scene.seed);
  std::vector<PlacedDefect> placed;
  for (const config::PlantedDefect& d : scene.defects) {
    const SurfacePoint surface = nearest_surface_point(nominal, d.center_in_part);
    PlacedDefect p;
    p.nominal = surface.point;
    p.normal = surface.normal;
    p.real = p.nominal + deviation.at(p.nominal) * p.normal;
    placed.push_back(p);
  }
  return placed;
}

ProjectorModel::ProjectorModel(const config::SceneConfig& scene, const Mesh& nominal, const Eigen::Vector3d& origin,
                               std::size_t index)
    : projector_(scene.projector), origin_(origin), seed_(scene.seed ^ 0x6c61736572ull ^ (index * 0x9e3779b97f4a7c15ull)) {
  if (!projector_.pose_error || projector_.alignment_residual_mm <= 0 || nominal.vertices.empty()) return;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const auto& v : nominal.vertices) centre += v.cast<double>();
  centre /= static_cast<double>(nominal.vertices.size());
  std::mt19937_64 random(seed_);
  std::uniform_real_distribution<double> unit(-1, 1);
  const auto direction = [&] {
    Eigen::Vector3d d(unit(random), unit(random), unit(random));
    return d.norm() > 1e-6 ? Eigen::Vector3d(d.normalized()) : Eigen::Vector3d(Eigen::Vector3d::UnitZ());
  };
  // A rotation about the part's centre and a shift, both of unit size, then
  // scaled (the displacement is linear in them at these sizes) to the residual.
  const Eigen::Vector3d axis = direction(), shift = direction();
  const auto error = [&](double scale) {
    const Eigen::Quaterniond q(Eigen::AngleAxisd(scale * 1e-3, axis));
    return Rigid3d(q, centre - q * centre + scale * 0.5 * shift);
  };
  const Rigid3d unit_error = error(1);
  double square = 0;
  for (const auto& v : nominal.vertices) {
    const Eigen::Vector3d p = v.cast<double>();
    square += (unit_error * p - p).squaredNorm();
  }
  const double rms = std::sqrt(square / static_cast<double>(nominal.vertices.size()));
  true_from_calibrated_ = error(projector_.alignment_residual_mm / rms);
}

ProjectorModel::Beam ProjectorModel::beam_to(const Eigen::Vector3d& commanded) const {
  const Eigen::Vector3d origin = true_from_calibrated_ * origin_;
  Eigen::Vector3d target = true_from_calibrated_ * commanded;
  Eigen::Vector3d direction = (target - origin).normalized();
  if (projector_.pointing_jitter_mm > 0) {
    std::mt19937_64 random(point_seed(commanded, seed_));
    std::normal_distribution<double> normal(0, projector_.pointing_jitter_mm);
    const Eigen::Vector3d u = direction.unitOrthogonal(), w = direction.cross(u);
    target += normal(random) * u + normal(random) * w;
    direction = (target - origin).normalized();
  }
  return {origin, direction};
}

SurfaceHit hit_real_surface(const ProjectorModel::Beam& beam, const Eigen::Vector3d& nominal_point,
                            const Eigen::Vector3d& normal, const SurfaceDeviation& deviation) {
  const Eigen::Vector3d on_plane = nominal_point + deviation.at(nominal_point) * normal;
  const double along = beam.direction.dot(normal);
  if (std::abs(along) < 1e-6) return {on_plane, 0};  // grazing: the aimed point stands for it
  const double s = (on_plane - beam.origin).dot(normal) / along;
  return {beam.origin + s * beam.direction, std::abs(along)};
}

}  // namespace thermocell::sim
