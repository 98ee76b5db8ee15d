#pragma once

#include <Eigen/Core>

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "config/pod_capability.hpp"
#include "reconstruction/camera/pose_selection.hpp"
#include "reconstruction/geometry/rigid.hpp"
#include "reconstruction/mesh/cad_import.hpp"
#include "reconstruction/mesh/overlay.hpp"
#include "reconstruction/pipeline/pipeline.hpp"

namespace thermocell::config {

// The inspected part's surface: a mesh file, or one of the parametric shapes that
// tests and the simulator generate (ARCHITECTURE.md "Reference values").
struct PartConfig {
  enum class Kind { MeshFile, FlatPlate, CylinderSector, DomeSector };
  Kind kind = Kind::MeshFile;
  std::filesystem::path mesh_file;  // Kind::MeshFile; .stl, .ply, or a STEP or IGES part
  // Parametric shapes, in part coordinates. The plate spans x in [-length/2, length/2],
  // y in [-width/2, width/2] at z = 0. The cylinder sector has its axis along y
  // through (0, 0, -radius), so its crest lies on z = 0 with normal +z, arc length
  // along x. The dome is a sphere cap of that radius with its apex at the origin and
  // an arc length (apex to rim, times two) of `length_mm`.
  double radius_mm = 0;
  double length_mm = 0;  // plate x extent, cylinder arc length, dome arc diameter
  double width_mm = 0;   // plate y extent, cylinder axial width
  double vertex_spacing_mm = 0;
  CadTessellation tessellation;  // of a STEP or IGES part (last: tests build parts by position)
};

// One lock-in measurement of a field (ARCHITECTURE.md "One field, end to end", 3).
struct LockInStep {
  double frequency_hz = 0;
  int transient_periods = 0;    // discarded while the surface settles
  int measurement_periods = 0;  // demodulated
  double frame_rate_hz = 0;     // camera rate for this frequency: >= 10 frames per period
};

struct Excitation {
  double amplitude_pct = 0;  // of full lamp power; the sine swings offset +- amplitude
  double offset_pct = 0;
};

struct RobotMotion {
  enum class Kind { Ptp, Lin };
  // KRC $BASE index the field poses are given in. The KRC holds base_from_robroot
  // itself ($BASE) and reports $POS_ACT in that base, so the robot pose thermocell
  // reads is already in part coordinates: the chain has no factor of ours.
  int base_number = 1;
  int tool_number = 0;  // KRC $TOOL index commanded (0: flange)
  Kind motion = Kind::Ptp;
  double speed_pct = 30;  // of the robot's maximum; T1 limits it further
};

struct FieldPlan {
  int id = 0;
  // Where the camera must be, in the base frame (= part coordinates). The sequencer
  // turns it into a flange target with the calibrated flange_from_cam.
  Rigid3d base_from_cam;
  std::vector<Eigen::Vector3d> reference_points_in_part;  // projected by the laser for PnP
  // The cell projector that draws each point (thermocell-plan --cell assigns them);
  // empty: the cell's only projector.
  std::vector<std::string> reference_projectors;
};

using thermocell::PoseMethod;  // reconstruction/camera/pose_selection.hpp
using thermocell::to_string;
enum class FieldOrder { AsPlanned, Spread };

struct PlanConfig {
  std::filesystem::path file;
  std::string name;
  PartConfig part;
  std::string material;
  double diffusivity_mm2_s = 0;
  double conductivity_w_mk = 0.6;  // CFRP through the thickness
  double thickness_mm = 0;         // 0: unknown, taken as thick
  // Diffusivity along the fibres over that through the thickness (across the
  // fibres: the same): how far heat flows round a narrow defect.
  double in_plane_anisotropy = 1;
  RobotMotion robot;
  PoseMethod pose_method = PoseMethod::Pnp;
  FieldOrder field_order = FieldOrder::AsPlanned;
  Excitation excitation;
  std::vector<LockInStep> lockin;
  int frames_per_reference_point = 4;  // averaged for spot detection
  std::vector<FieldPlan> fields;
  // CAD data laid over the model (reconstruction/mesh/overlay.hpp), read when the plan is.
  std::vector<Overlay> overlays;
  std::optional<PodCapability> pod;  // the plan's POD study, when it names one
  void check() const;  // the key table's ranges and rules (config::check_keys); throws Error
};

std::string_view to_string(FieldOrder order);
std::string_view to_string(PartConfig::Kind kind);
std::string_view to_string(RobotMotion::Kind kind);

// The plan settings a generated plan starts from when no template plan is given:
// the seed thesis' lock-in plan (ARCHITECTURE.md "Reference values") at 20 frames
// per period, CFRP, PnP poses and the spread field order.
PlanConfig default_plan_settings();

// What the plan sets of the one reconstruction (reconstruction/pipeline): its pose
// method, frequencies, laminate, reference points and overlays; `projectors`, the
// cell's, say which draws each defect's outline.
PipelineSettings pipeline_settings(const PlanConfig& plan, std::vector<ProjectorSite> projectors = {});

}  // namespace thermocell::config
