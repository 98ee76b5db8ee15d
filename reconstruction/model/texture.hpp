#pragma once

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string_view>
#include <vector>

#include "reconstruction/mesh/mesh.hpp"
#include "reconstruction/camera/projection.hpp"

// Every field's amplitude and phase images mapped onto the part's vertices and
// stitched; one layer per lock-in frequency. Per vertex the model keeps which
// field and pixel its value came from and how many fields saw it.
namespace thermocell {

struct LayerImages {
  double frequency_hz = 0;
  cv::Mat amplitude;  // CV_32FC1, the camera's resolution
  cv::Mat phase;      // CV_32FC1, rad
};

struct FieldData {
  int field_id = 0;
  ViewCamera camera;
  std::vector<LayerImages> layers;
};

// A detector pixel that does not follow the lamps' modulation (stuck or dead: its
// lock-in amplitude under kUnmodulatedFraction of its eight neighbours' median at
// every frequency) has a phase of pure noise, which a vertex sampling it would
// carry into the model as a defect's contrast. Such pixels are replaced by their
// neighbours: the amplitude's median and the phase's circular mean. Thermal
// images are smooth over a pixel (the heat diffuses over millimetres; a defect
// changes the amplitude by tens of percent), so no measured pixel is under a
// quarter of its neighbours. Only pixels among lit ones count: off the part the
// amplitude is noise, under a twentieth of the lit part's (its 90th percentile),
// and a pixel there that is a quarter of its neighbours by chance is neither stuck
// nor seen by a vertex. Returns how many pixels were repaired (the outermost rows
// and columns, with fewer neighbours, are left as measured); the field's files keep
// the raw images.
inline constexpr float kUnmodulatedFraction = 0.25f;
inline constexpr float kLitFraction = 0.05f;
int repair_unmodulated_pixels(FieldData& field);

enum class StitchPolicy {
  BestView,   // the value from the field with the highest view_score
  FirstWins,  // the seed thesis: the first field that saw the vertex
  Feathered,  // view_score-weighted mean over every field (phase as a unit vector)
};
std::string_view to_string(StitchPolicy policy);

// How well a field sees a vertex: cos(incidence) for the resolution along the
// slope, 1 / depth for the resolution on the part, and 1 - 0.5 (r / r_corner)^2 so
// the image centre (least distortion, most even lamp heating) wins over the edge.
double view_score(const VisibleVertex& sample, const CameraIntrinsics& camera);

struct TextureLayer {
  double frequency_hz = 0;
  std::vector<float> amplitude;  // NaN where no field saw the vertex
  std::vector<float> phase;
};

struct Coverage {
  std::size_t vertices = 0;
  std::size_t unseen_vertices = 0;
  double area_mm2 = 0;
  double unseen_area_mm2 = 0;
  double seen_fraction() const { return area_mm2 > 0 ? 1 - unseen_area_mm2 / area_mm2 : 0; }
};

class TexturedModel {
 public:
  TexturedModel(const Mesh& mesh, std::vector<double> frequencies_hz, StitchPolicy policy);

  // `visible`: what FieldProjector found for this field's camera.
  void add_field(const FieldData& field, const std::vector<VisibleVertex>& visible);
  // Normalises the feathered sums; call once after the last field.
  void finish();

  const std::vector<TextureLayer>& layers() const { return layers_; }
  const std::vector<int>& source_field() const { return source_field_; }  // -1: unseen
  const std::vector<Eigen::Vector2f>& source_pixel() const { return source_pixel_; }
  const std::vector<std::uint16_t>& fields_seen() const { return fields_seen_; }
  Coverage coverage(const std::vector<float>& vertex_areas) const;

 private:
  std::size_t vertex_count_;
  StitchPolicy policy_;
  std::vector<TextureLayer> layers_;
  std::vector<float> best_score_;
  std::vector<int> source_field_;
  std::vector<Eigen::Vector2f> source_pixel_;
  std::vector<std::uint16_t> fields_seen_;
  // Feathered: per layer, sum of w A, w cos(phi), w sin(phi), w.
  std::vector<std::vector<Eigen::Vector4f>> feather_;
};

// Textures `fields` into `model`, the projections (FieldProjector::visible_vertices,
// most of the work) on `threads` workers with a projector each. The model takes the
// fields in their order whichever projection ends first, so the result is the
// one-thread build's exactly. A projection that throws is rethrown once the others
// are done. `seconds_per_field`, when given, gets each field's projection and
// stitching time.
void texture_fields(const Mesh& mesh, const MeshIndex& index, const std::vector<FieldData>& fields,
                    TexturedModel& model, int threads, std::vector<double>* seconds_per_field = nullptr);

// Bilinear sample of a CV_32FC1 image at a pixel (OpenCV convention).
float sample_bilinear(const cv::Mat& image, float u, float v);
// The same for a phase image (rad): as a unit vector where the four neighbours
// straddle the wrap, so the interpolation never averages +pi and -pi into 0.
float sample_phase(const cv::Mat& phase, float u, float v);

// Thermo-tomography: one layer per frequency, the surface offset inward by the
// thermal diffusion length mu = sqrt(alpha / (pi f)) along the vertex normals.
struct TomographyLayer {
  double frequency_hz = 0;
  double depth_mm = 0;
  std::vector<Eigen::Vector3f> positions;
  const TextureLayer* values = nullptr;
};
std::vector<TomographyLayer> build_tomography(const Mesh& mesh, const TexturedModel& model, double diffusivity_mm2_s);

// Defects on the layers: phase contrast against the local sound-area background
// (robust median over a grid of background_radius cells), threshold at
// threshold_sigma robust standard deviations, connected components over the mesh
// grown down to grow_sigma.
struct DefectOptions {
  double background_radius_mm = 40;
  double threshold_sigma = 5;
  // A component seeded above threshold_sigma grows over its neighbours above
  // grow_sigma (hysteresis, as Canny links edges): where noise makes a weak
  // defect's edge ragged, its footprint stays one piece instead of fragments whose
  // centroids miss its centre. A noise vertex alone never starts one.
  double grow_sigma = 2.5;
  double min_contrast_rad = 0.005;  // below this a component is noise, whatever sigma says
  double min_area_mm2 = 8;  // of a component's vertices above the threshold
  // Vertices closer than this to the mesh's boundary are not judged: their
  // background is one-sided and the part's edge conducts heat differently.
  double edge_margin_mm = 10;
};

// Per vertex, the phase against the sound-area background around it (a robust
// median over cells of background_radius_mm / 2, so that a defect smaller than the
// radius does not move it), wrapped to [-pi, pi]; NaN where no field saw the vertex.
// What the defect detector thresholds and the layer colour maps show: a field's own
// phase offset and the lamps' slow non-uniformity are gone from it.
std::vector<float> phase_contrast(const Mesh& mesh, const std::vector<float>& phase, double background_radius_mm);
// 1.4826 * the median |value|: the standard deviation of Gaussian noise, unmoved by
// the few vertices of defects. Nothing when no value is finite.
std::optional<double> robust_sigma(const std::vector<float>& contrast);

// How much a stitched layer steps where the source field changes: the median
// |difference| of the contrast across mesh edges whose two ends came from different
// fields, against the same over edges within one field (the noise between
// neighbours). On a sound part, a seam shows when the first exceeds the second.
struct SeamStep {
  std::size_t border_edges = 0;
  double across_rad = NAN;
  double within_rad = NAN;
};
SeamStep seam_step(const Mesh& mesh, const std::vector<int>& source_field, const std::vector<float>& contrast);

// Per vertex, the distance along the mesh to its nearest boundary vertex, up to
// `limit_mm` (farther vertices get +infinity).
std::vector<float> boundary_distance(const Mesh& mesh, const VertexAdjacency& adjacency, double limit_mm);

struct Defect {
  int id = 0;
  // Place and size on the layer where the defect stands out most (texture.cpp).
  Eigen::Vector3d centroid_in_part = Eigen::Vector3d::Zero();  // contrast-weighted, on the surface
  double area_mm2 = 0;
  double equivalent_diameter_mm = 0;
  Eigen::AlignedBox3d bounds;
  std::size_t depth_layer = 0;  // index of the shallowest layer (highest frequency) that shows it
  double depth_mm = 0;          // that layer's depth
  double contrast_rad = 0;      // mean phase contrast on that layer
  std::vector<int> fields;      // the fields its values came from
  std::vector<std::size_t> layers;  // every layer it appears on
  // Per layer, the phase contrast at its core (the strongest quarter of its
  // footprint above the threshold, on the layer where it stands out most; NaN where
  // unseen): what its depth is inverted from.
  std::vector<double> core_contrast_rad;
  // Its edge on the mesh, in part coordinates, for the projector to draw: where the
  // contrast falls to half its core value on the layer where it stands out most,
  // simplified to within kOutlineToleranceMm. A closed polyline, the first point not
  // repeated; empty when no closed contour was found.
  std::vector<Eigen::Vector3d> outline_in_part;
  // The diameter of the circle of the outline's area (0: no outline): on a wide
  // defect its size; around a narrow one the half level lies outside the edge.
  double outline_diameter_mm = 0;
};
// Within this, a worker marks along the projected line.
constexpr double kOutlineToleranceMm = 0.2;

// `thresholds_rad`, when given, gets each layer's contrast threshold (5 sigma of its
// noise or min_contrast_rad): what the report's detectability claim is made from.
std::vector<Defect> detect_defects(const Mesh& mesh, const VertexAdjacency& adjacency, const std::vector<float>& areas,
                                   const TexturedModel& model, const std::vector<TomographyLayer>& layers,
                                   const DefectOptions& options, std::vector<double>* thresholds_rad = nullptr);

}  // namespace thermocell
