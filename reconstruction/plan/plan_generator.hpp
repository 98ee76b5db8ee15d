#pragma once

#include <string>
#include <vector>

#include "reconstruction/camera/camera.hpp"
#include "reconstruction/mesh/mesh.hpp"
#include "reconstruction/geometry/rigid.hpp"

// Plan generation (thermocell-plan): covers a part's
// mesh with camera fields and places each field's laser reference points. The seed
// thesis placed both by hand in CATIA.
//
// Fields lie on a grid over the part's surface coordinates, so the plan reads like
// the hand-made ones (rows along the part's long side, serpentine): the part's
// best-fit plane, or for a shell that turns too far for a plane (a fuselage half
// barrel) its cylinder unrolled along the arc. Each camera stands on the surface
// normal at the stand-off, its image width along the long side. A field's "inner
// footprint" is its image minus overlap / 2 at each side; the grid is refined until
// the inner footprints see every vertex, which makes neighbouring fields share at
// least `overlap` of their image, also where the surface turns away. Every normal
// must lie within kMaxNormalTiltDeg of the plane's normal or of the cylinder's
// radius: a closed barrel, or a part with flanges, is planned in pieces.
namespace thermocell {

inline constexpr double kMaxNormalTiltDeg = 75;

struct PlanRequest {
  CameraIntrinsics camera;
  double standoff_mm = 550;
  double overlap = 0.1;  // fraction of the image width and height shared by neighbouring fields
  // Reference points: one per cell of a columns x rows grid over the image.
  int point_columns = 3;
  int point_rows = 3;
  // Image fraction kept free of reference points at each side, so that a spot stays
  // in the image when the robot misses its pose by a few mm (the seed thesis' robot
  // error is up to 2.6 mm, about 10 px at 550 mm) and away from the lens' edge.
  double point_margin = 0.15;
};

// What a plan's field says (config::FieldPlan has the same members).
struct FieldLayout {
  int id = 0;
  Rigid3d base_from_cam;  // where the camera stands, in part coordinates
  std::vector<Eigen::Vector3d> reference_points_in_part;
};

struct PlannedField {
  FieldLayout plan;
  int row = 0;
  int column = 0;
  // Of the reference points: the standard deviation of their depths along the
  // camera axis (mm), and the ratio of the smallest to the middle singular value
  // of the centred set, which the PnP solver choice looks at (kPlanarRatio,
  // kDltMinRatio in reconstruction/camera/pnp.hpp).
  double points_depth_spread_mm = 0;
  double points_singular_value_ratio = 0;
};

struct GeneratedPlan {
  std::vector<PlannedField> fields;  // ids 1..N in serpentine order
  bool cylinder = false;             // the grid was laid on the part's cylinder, not its plane
  int columns = 0;                   // grid along the part's long side
  int rows = 0;
  double footprint_width_mm = 0;  // of one image at the stand-off, pinhole
  double footprint_height_mm = 0;
  double covered_fraction = 0;        // of the surface area, seen by at least one field
  double inner_covered_fraction = 0;  // seen inside some field's inner footprint
};

// Throws std::runtime_error saying why when the mesh cannot be planned: empty, not
// a height field, the request out of range, or a field without enough visible
// surface for its reference points.
GeneratedPlan generate_fields(const Mesh& mesh, const PlanRequest& request);

}  // namespace thermocell
