#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "config/scene.hpp"
#include "reconstruction/mesh/mesh.hpp"
#include "reconstruction/geometry/rigid.hpp"

// Where the scene file's words put things in the simulated world, in one place:
// the renderer, the projector model and the grader (sim/truth/grader.hpp) all ask
// here, so that the point where a defect is rendered is the point its truth uses.
namespace thermocell::sim {

// The real part's deviation from its CAD mesh along the normal (mm): a seeded sum
// of four plane waves in the part's coordinates, scaled so that its peak is the
// scene's amplitude. Smooth over the wavelength, like springback and waviness.
class SurfaceDeviation {
 public:
  SurfaceDeviation(const config::PartDeviation& deviation, std::uint64_t seed);
  double at(const Eigen::Vector3d& point_in_part) const;
  bool none() const { return amplitude_ == 0; }

 private:
  double amplitude_ = 0;
  std::vector<Eigen::Vector3d> waves_;  // wave vectors, rad/mm
  std::vector<double> phases_;
};

// The part the renderer sees: each vertex of the nominal mesh moved along its
// normal by the deviation. Normals are kept (the deviation's slope is
// amplitude / wavelength, a few mrad).
Mesh real_surface(const Mesh& nominal, const SurfaceDeviation& deviation);

// The point of the nominal surface nearest to `p` and the outward normal there: the
// nearest vertex's tangent plane stands for the surface (off by spacing^2 / 2R on a
// curved part, micrometres for the shipped parts). An empty mesh: `p` itself.
struct SurfacePoint {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
};
SurfacePoint nearest_surface_point(const Mesh& nominal, const Eigen::Vector3d& p);

// A planted defect in the world: `nominal` is the point of the CAD surface nearest
// to the scene's centre_mm (its truth, in part coordinates, as an examiner would
// mark it on the CAD model), `real` the same point on the real surface.
struct PlacedDefect {
  Eigen::Vector3d nominal = Eigen::Vector3d::Zero();
  Eigen::Vector3d real = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // outward
};

std::vector<PlacedDefect> place_defects(const config::SceneConfig& scene, const Mesh& nominal);

// The projector as it truly stands: a rigid error of its calibrated pose whose RMS
// displacement over the part's vertices is the alignment residual it reports
// (scene projector.pose_error), and a per-point pointing jitter across the beam,
// seeded by the commanded point so that the same point is always lit the same way.
class ProjectorModel {
 public:
  // `origin`: where the cell calibrated the projector (the scene's
  // projector.position_mm when it stands alone); `index`: its place in the cell,
  // which seeds its own pose error and jitter (0 keeps a one-projector scene's).
  ProjectorModel(const config::SceneConfig& scene, const Mesh& nominal, const Eigen::Vector3d& origin, std::size_t index = 0);
  ProjectorModel(const config::SceneConfig& scene, const Mesh& nominal)
      : ProjectorModel(scene, nominal, scene.projector.position_in_part) {}

  struct Beam {
    Eigen::Vector3d origin = Eigen::Vector3d::Zero();
    Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  // unit, towards the part
  };
  // The beam the projector truly sends when asked to light `commanded` (part coordinates).
  Beam beam_to(const Eigen::Vector3d& commanded) const;
  const Rigid3d& true_from_calibrated() const { return true_from_calibrated_; }

 private:
  config::SceneProjector projector_;
  Eigen::Vector3d origin_;
  std::uint64_t seed_ = 0;
  Rigid3d true_from_calibrated_;
};

// Where a beam meets the real surface, given the nominal surface point and normal
// nearest to where it was aimed: the deviation's plane through that point.
struct SurfaceHit {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  double cos_incidence = 1;  // between the beam and the normal
};
SurfaceHit hit_real_surface(const ProjectorModel::Beam& beam, const Eigen::Vector3d& nominal_point,
                            const Eigen::Vector3d& normal, const SurfaceDeviation& deviation);

}  // namespace thermocell::sim
