#include "reconstruction/model/texture.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <functional>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <queue>
#include <set>
#include <thread>
#include <unordered_map>

#include "core/enum_names.hpp"
#include "reconstruction/model/outline.hpp"
#include "reconstruction/model/thermal.hpp"

namespace thermocell {

constexpr std::string_view kStitchPolicyNames[] = {"best_view", "first_wins", "feathered"};

std::string_view to_string(StitchPolicy policy) {
  return name_at(kStitchPolicyNames, policy);
}

double view_score(const VisibleVertex& s, const CameraIntrinsics& camera) {
  const double du = s.u - camera.cx, dv = s.v - camera.cy;
  const double corner2 = std::pow(std::max(camera.cx, camera.width_px - camera.cx), 2) +
                         std::pow(std::max(camera.cy, camera.height_px - camera.cy), 2);
  return s.cos_incidence * (1 - 0.5 * (du * du + dv * dv) / corner2) / s.depth_mm;
}

float sample_bilinear(const cv::Mat& image, float u, float v) {
  const int u0 = std::clamp(static_cast<int>(std::floor(u)), 0, image.cols - 2);
  const int v0 = std::clamp(static_cast<int>(std::floor(v)), 0, image.rows - 2);
  const float fu = u - static_cast<float>(u0), fv = v - static_cast<float>(v0);
  const float* r0 = image.ptr<float>(v0);
  const float* r1 = image.ptr<float>(v0 + 1);
  return (1 - fv) * ((1 - fu) * r0[u0] + fu * r0[u0 + 1]) + fv * ((1 - fu) * r1[u0] + fu * r1[u0 + 1]);
}

float sample_phase(const cv::Mat& phase, float u, float v) {
  const int u0 = std::clamp(static_cast<int>(std::floor(u)), 0, phase.cols - 2);
  const int v0 = std::clamp(static_cast<int>(std::floor(v)), 0, phase.rows - 2);
  const float fu = u - static_cast<float>(u0), fv = v - static_cast<float>(v0);
  const float w[4] = {(1 - fu) * (1 - fv), fu * (1 - fv), (1 - fu) * fv, fu * fv};
  const float p[4] = {phase.at<float>(v0, u0), phase.at<float>(v0, u0 + 1), phase.at<float>(v0 + 1, u0),
                      phase.at<float>(v0 + 1, u0 + 1)};
  const auto [lo, hi] = std::minmax({p[0], p[1], p[2], p[3]});
  if (hi - lo < static_cast<float>(M_PI)) return w[0] * p[0] + w[1] * p[1] + w[2] * p[2] + w[3] * p[3];
  float c = 0, s = 0;
  for (int k = 0; k < 4; ++k) {
    c += w[k] * std::cos(p[k]);
    s += w[k] * std::sin(p[k]);
  }
  return std::atan2(s, c);
}

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// The upper median; reorders `values` (a vector, or the eight neighbours of a pixel).
template <class Values>
float median(Values& values) {
  const auto middle = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), middle, values.end());
  return *middle;
}

}  // namespace

int repair_unmodulated_pixels(FieldData& field) {
  if (field.layers.empty()) return 0;
  const int rows = field.layers[0].amplitude.rows, cols = field.layers[0].amplitude.cols;
  for (const LayerImages& l : field.layers) {
    if (l.amplitude.rows != rows || l.amplitude.cols != cols || l.phase.size() != l.amplitude.size() ||
        l.amplitude.type() != CV_32FC1 || l.phase.type() != CV_32FC1) {
      return 0;  // images of other sizes: nothing to compare pixel by pixel
    }
  }
  const auto neighbours = [](const cv::Mat& image, int y, int x) {
    std::array<float, 8> v{};
    std::size_t k = 0;
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        if (dx != 0 || dy != 0) v[k++] = image.at<float>(y + dy, x + dx);
      }
    }
    return v;
  };
  std::vector<float> lit_floor;
  for (const LayerImages& l : field.layers) {
    std::vector<float> all(l.amplitude.begin<float>(), l.amplitude.end<float>());
    const auto p90 = all.begin() + static_cast<std::ptrdiff_t>(all.size() * 9 / 10);
    std::nth_element(all.begin(), p90, all.end());
    lit_floor.push_back(kLitFraction * *p90);
  }
  std::vector<cv::Point> bad;
  for (int y = 1; y + 1 < rows; ++y) {
    for (int x = 1; x + 1 < cols; ++x) {
      bool unmodulated = true;
      for (std::size_t k = 0; k < field.layers.size(); ++k) {
        std::array<float, 8> around_values = neighbours(field.layers[k].amplitude, y, x);
        const float around = median(around_values);
        if (!(around > lit_floor[k] && field.layers[k].amplitude.at<float>(y, x) < kUnmodulatedFraction * around)) {
          unmodulated = false;
          break;
        }
      }
      if (unmodulated) bad.emplace_back(x, y);
    }
  }
  // Replaced from their good neighbours only: two bad pixels side by side must not
  // lend each other their noise.
  cv::Mat is_bad(rows, cols, CV_8UC1, cv::Scalar(0));
  for (const cv::Point& p : bad) is_bad.at<std::uint8_t>(p) = 1;
  for (LayerImages& l : field.layers) {
    for (const cv::Point& p : bad) {
      std::vector<float> amplitudes;
      double c = 0, s = 0;
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const cv::Point q(p.x + dx, p.y + dy);
          if (is_bad.at<std::uint8_t>(q) != 0) continue;  // itself included
          amplitudes.push_back(l.amplitude.at<float>(q));
          c += std::cos(l.phase.at<float>(q));
          s += std::sin(l.phase.at<float>(q));
        }
      }
      if (amplitudes.empty()) continue;  // a 3 x 3 block of bad pixels: nothing to take from
      l.amplitude.at<float>(p) = median(amplitudes);
      l.phase.at<float>(p) = static_cast<float>(std::atan2(s, c));
    }
  }
  return static_cast<int>(bad.size());
}

TexturedModel::TexturedModel(const Mesh& mesh, std::vector<double> frequencies_hz, StitchPolicy policy)
    : vertex_count_(mesh.vertices.size()),
      policy_(policy),
      best_score_(vertex_count_, -INFINITY),
      source_field_(vertex_count_, -1),
      source_pixel_(vertex_count_, Eigen::Vector2f::Zero()),
      fields_seen_(vertex_count_, 0) {
  for (double f : frequencies_hz) {
    layers_.push_back({f, std::vector<float>(vertex_count_, kNaN), std::vector<float>(vertex_count_, kNaN)});
    if (policy == StitchPolicy::Feathered) feather_.emplace_back(vertex_count_, Eigen::Vector4f::Zero());
  }
}

void TexturedModel::add_field(const FieldData& field, const std::vector<VisibleVertex>& visible) {
  // Which of the field's images belongs to which layer.
  std::vector<const LayerImages*> images(layers_.size(), nullptr);
  for (const auto& image : field.layers) {
    for (std::size_t l = 0; l < layers_.size(); ++l) {
      if (std::abs(image.frequency_hz - layers_[l].frequency_hz) < 1e-9) images[l] = &image;
    }
  }
  for (const VisibleVertex& s : visible) {
    const auto v = s.vertex;
    const auto score = static_cast<float>(view_score(s, field.camera.intrinsics));
    if (fields_seen_[v] < std::numeric_limits<std::uint16_t>::max()) ++fields_seen_[v];
    const bool take = policy_ == StitchPolicy::FirstWins ? source_field_[v] < 0 : score > best_score_[v];
    if (policy_ == StitchPolicy::Feathered) {
      for (std::size_t l = 0; l < layers_.size(); ++l) {
        if (images[l] == nullptr) continue;
        const float a = sample_bilinear(images[l]->amplitude, s.u, s.v);
        const float p = sample_phase(images[l]->phase, s.u, s.v);
        feather_[l][v] += Eigen::Vector4f(score * a, score * std::cos(p), score * std::sin(p), score);
      }
    } else if (take) {
      for (std::size_t l = 0; l < layers_.size(); ++l) {
        if (images[l] == nullptr) continue;
        layers_[l].amplitude[v] = sample_bilinear(images[l]->amplitude, s.u, s.v);
        layers_[l].phase[v] = sample_phase(images[l]->phase, s.u, s.v);
      }
    }
    if (take) {
      best_score_[v] = score;
      source_field_[v] = field.field_id;
      source_pixel_[v] = Eigen::Vector2f(s.u, s.v);
    }
  }
}

void TexturedModel::finish() {
  if (policy_ != StitchPolicy::Feathered) return;
  for (std::size_t l = 0; l < layers_.size(); ++l) {
    for (std::size_t v = 0; v < vertex_count_; ++v) {
      const Eigen::Vector4f& sum = feather_[l][v];
      if (sum(3) <= 0) continue;
      layers_[l].amplitude[v] = sum(0) / sum(3);
      layers_[l].phase[v] = std::atan2(sum(2), sum(1));
    }
  }
}

void texture_fields(const Mesh& mesh, const MeshIndex& index, const std::vector<FieldData>& fields,
                    TexturedModel& model, int threads, std::vector<double>* seconds_per_field) {
  using Clock = std::chrono::steady_clock;
  const auto seconds_since = [](Clock::time_point start) {
    return std::chrono::duration<double>(Clock::now() - start).count();
  };
  std::vector<double> seconds(fields.size(), 0.0);
  if (threads <= 1 || fields.size() < 2) {
    FieldProjector projector(mesh, index);
    for (std::size_t i = 0; i < fields.size(); ++i) {
      const auto start = Clock::now();
      model.add_field(fields[i], projector.visible_vertices(fields[i].camera));
      seconds[i] = seconds_since(start);
    }
  } else {
    std::vector<std::optional<std::vector<VisibleVertex>>> visible(fields.size());
    std::mutex mutex;
    std::condition_variable projected;
    std::atomic<std::size_t> next{0};
    std::exception_ptr failure;
    const auto work = [&] {
      FieldProjector projector(mesh, index);
      for (std::size_t i; (i = next.fetch_add(1)) < fields.size();) {
        const auto start = Clock::now();
        std::vector<VisibleVertex> result;
        std::exception_ptr error;
        try {
          result = projector.visible_vertices(fields[i].camera);
        } catch (...) {
          error = std::current_exception();
        }
        {
          const std::lock_guard lock(mutex);
          if (error && !failure) failure = error;
          visible[i] = std::move(result);
          seconds[i] = seconds_since(start);
        }
        projected.notify_all();
      }
    };
    std::vector<std::jthread> workers;
    for (int t = 0; t < std::min<int>(threads, static_cast<int>(fields.size())); ++t) workers.emplace_back(work);
    for (std::size_t i = 0; i < fields.size(); ++i) {
      std::vector<VisibleVertex> mine;
      {
        std::unique_lock lock(mutex);
        projected.wait(lock, [&] { return visible[i].has_value(); });
        mine = std::move(*visible[i]);
        visible[i].reset();
      }
      const auto start = Clock::now();
      model.add_field(fields[i], mine);
      seconds[i] += seconds_since(start);
    }
    workers.clear();  // joins
    if (failure) std::rethrow_exception(failure);
  }
  if (seconds_per_field != nullptr) *seconds_per_field = std::move(seconds);
}

Coverage TexturedModel::coverage(const std::vector<float>& vertex_areas) const {
  Coverage c;
  c.vertices = vertex_count_;
  for (std::size_t v = 0; v < vertex_count_; ++v) {
    c.area_mm2 += vertex_areas[v];
    if (fields_seen_[v] == 0) {
      ++c.unseen_vertices;
      c.unseen_area_mm2 += vertex_areas[v];
    }
  }
  return c;
}

std::vector<TomographyLayer> build_tomography(const Mesh& mesh, const TexturedModel& model, double diffusivity_mm2_s) {
  std::vector<TomographyLayer> out;
  for (const TextureLayer& layer : model.layers()) {
    TomographyLayer t;
    t.frequency_hz = layer.frequency_hz;
    t.depth_mm = thermal_diffusion_length_mm(diffusivity_mm2_s, layer.frequency_hz);
    t.positions.resize(mesh.vertices.size());
    const auto depth = static_cast<float>(t.depth_mm);
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v) t.positions[v] = mesh.vertices[v] - depth * mesh.normals[v];
    t.values = &layer;
    out.push_back(std::move(t));
  }
  // Shallowest first: highest frequency.
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.depth_mm < b.depth_mm; });
  return out;
}

namespace {

// The sound-area background of a value on the mesh: medians over cells of
// radius / 2, then at each vertex the median of the 27 cells around its own. A
// defect smaller than about the radius does not move it.
std::vector<float> local_background(const Mesh& mesh, const std::vector<float>& values, double radius_mm) {
  const float cell = static_cast<float>(radius_mm / 2);
  const auto key_of = [&](const Eigen::Vector3f& p, int dx, int dy, int dz) {
    const long x = std::lround(std::floor(p.x() / cell)) + dx, y = std::lround(std::floor(p.y() / cell)) + dy,
               z = std::lround(std::floor(p.z() / cell)) + dz;
    return (static_cast<std::uint64_t>(x & 0x1FFFFF) << 42) | (static_cast<std::uint64_t>(y & 0x1FFFFF) << 21) |
           static_cast<std::uint64_t>(z & 0x1FFFFF);
  };
  std::unordered_map<std::uint64_t, std::vector<float>> cells;
  for (std::size_t v = 0; v < values.size(); ++v) {
    if (std::isfinite(values[v])) cells[key_of(mesh.vertices[v], 0, 0, 0)].push_back(values[v]);
  }
  std::unordered_map<std::uint64_t, float> cell_median;
  for (auto& [key, list] : cells) cell_median[key] = median(list);
  std::vector<float> background(values.size(), kNaN);
  std::unordered_map<std::uint64_t, float> memo;
  std::vector<float> around;
  for (std::size_t v = 0; v < values.size(); ++v) {
    if (!std::isfinite(values[v])) continue;
    const std::uint64_t own = key_of(mesh.vertices[v], 0, 0, 0);
    const auto known = memo.find(own);
    if (known != memo.end()) {
      background[v] = known->second;
      continue;
    }
    around.clear();
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dz = -1; dz <= 1; ++dz) {
          const auto it = cell_median.find(key_of(mesh.vertices[v], dx, dy, dz));
          if (it != cell_median.end()) around.push_back(it->second);
        }
      }
    }
    background[v] = memo[own] = median(around);
  }
  return background;
}

}  // namespace

std::vector<float> phase_contrast(const Mesh& mesh, const std::vector<float>& phase, double background_radius_mm) {
  const std::vector<float> background = local_background(mesh, phase, background_radius_mm);
  std::vector<float> contrast(phase.size(), kNaN);
  for (std::size_t v = 0; v < phase.size(); ++v) {
    if (std::isfinite(phase[v]) && std::isfinite(background[v])) {
      contrast[v] = std::remainder(phase[v] - background[v], static_cast<float>(2 * M_PI));
    }
  }
  return contrast;
}

std::optional<double> robust_sigma(const std::vector<float>& contrast) {
  std::vector<float> magnitudes;
  for (float c : contrast) {
    if (std::isfinite(c)) magnitudes.push_back(std::abs(c));
  }
  if (magnitudes.empty()) return std::nullopt;
  return 1.4826 * median(magnitudes);
}

SeamStep seam_step(const Mesh& mesh, const std::vector<int>& source_field, const std::vector<float>& contrast) {
  std::vector<float> across, within;
  for (const auto& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = t[static_cast<std::size_t>(k)], b = t[static_cast<std::size_t>((k + 1) % 3)];
      // Each interior edge is in two triangles: counted once, from its lower end.
      if (a > b || source_field[a] < 0 || source_field[b] < 0) continue;
      if (!std::isfinite(contrast[a]) || !std::isfinite(contrast[b])) continue;
      (source_field[a] == source_field[b] ? within : across).push_back(std::abs(contrast[a] - contrast[b]));
    }
  }
  SeamStep s;
  s.border_edges = across.size();
  if (!across.empty()) s.across_rad = median(across);
  if (!within.empty()) s.within_rad = median(within);
  return s;
}

std::vector<float> boundary_distance(const Mesh& mesh, const VertexAdjacency& adjacency, double limit_mm) {
  // A boundary edge belongs to one triangle only.
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> edge_count;
  for (const auto& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = t[static_cast<std::size_t>(k)], b = t[static_cast<std::size_t>((k + 1) % 3)];
      ++edge_count[{std::min(a, b), std::max(a, b)}];
    }
  }
  std::vector<float> distance(mesh.vertices.size(), std::numeric_limits<float>::infinity());
  using Entry = std::pair<float, std::uint32_t>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<>> queue;
  for (const auto& [edge, count] : edge_count) {
    if (count != 1) continue;
    for (const std::uint32_t v : {edge.first, edge.second}) {
      if (distance[v] != 0) queue.push({distance[v] = 0, v});
    }
  }
  while (!queue.empty()) {
    const auto [d, v] = queue.top();
    queue.pop();
    if (d > distance[v]) continue;
    for (auto k = adjacency.offsets[v]; k < adjacency.offsets[v + 1]; ++k) {
      const auto n = adjacency.neighbours[k];
      const float next = d + (mesh.vertices[n] - mesh.vertices[v]).norm();
      if (next < distance[n] && next <= limit_mm) queue.push({distance[n] = next, n});
    }
  }
  return distance;
}

std::vector<Defect> detect_defects(const Mesh& mesh, const VertexAdjacency& adjacency, const std::vector<float>& areas,
                                   const TexturedModel& model, const std::vector<TomographyLayer>& layers,
                                   const DefectOptions& options, std::vector<double>* thresholds_rad) {
  if (thresholds_rad != nullptr) thresholds_rad->assign(layers.size(), options.min_contrast_rad);
  struct Component {
    std::size_t layer;
    std::vector<std::uint32_t> vertices;
    std::vector<std::uint32_t> core;  // those above the threshold, not only the growth threshold
    Eigen::Vector3d centroid;
    double area;
    double contrast;
    double strength = 0;  // mean |contrast| over its layer's threshold
  };
  std::vector<Component> components;
  std::vector<std::vector<float>> contrasts(layers.size());  // per layer, per vertex
  const std::vector<float> to_edge = boundary_distance(mesh, adjacency, options.edge_margin_mm);
  for (std::size_t l = 0; l < layers.size(); ++l) {
    const std::vector<float>& phase = layers[l].values->phase;
    std::vector<float> contrast = phase_contrast(mesh, phase, options.background_radius_mm);
    const auto noise = robust_sigma(contrast);
    if (!noise) continue;
    const double sigma = *noise;
    const double threshold = std::max(options.threshold_sigma * sigma, options.min_contrast_rad);
    const double grow_threshold = std::min(threshold, std::max(options.grow_sigma * sigma, 0.5 * options.min_contrast_rad));
    if (thresholds_rad != nullptr) (*thresholds_rad)[l] = threshold;
    // 2: above the threshold (a seed), 1: above the growth threshold.
    std::vector<char> level(phase.size(), 0), visited(phase.size(), 0);
    for (std::size_t v = 0; v < phase.size(); ++v) {
      if (!std::isfinite(contrast[v]) || to_edge[v] < options.edge_margin_mm) continue;
      const double magnitude = std::abs(contrast[v]);
      level[v] = magnitude > threshold ? 2 : magnitude > grow_threshold ? 1 : 0;
    }
    for (std::uint32_t seed = 0; seed < phase.size(); ++seed) {
      if (level[seed] != 2 || visited[seed]) continue;
      Component c{l, {}, {}, Eigen::Vector3d::Zero(), 0, 0};
      std::vector<std::uint32_t> stack{seed};
      visited[seed] = 1;
      // Same sign only: a bright and a dark blob touching are two things.
      const bool positive = contrast[seed] > 0;
      while (!stack.empty()) {
        const auto v = stack.back();
        stack.pop_back();
        c.vertices.push_back(v);
        if (level[v] == 2) c.core.push_back(v);
        for (auto k = adjacency.offsets[v]; k < adjacency.offsets[v + 1]; ++k) {
          const auto n = adjacency.neighbours[k];
          if (level[n] != 0 && !visited[n] && (contrast[n] > 0) == positive) {
            visited[n] = 1;
            stack.push_back(n);
          }
        }
      }
      // The centroid weighs each vertex by its contrast: the centre of the thermal
      // signature, which the faint fringe the growth adds hardly moves.
      double weight = 0;
      for (const auto v : c.vertices) {
        c.area += areas[v];
        c.centroid += areas[v] * std::abs(contrast[v]) * mesh.vertices[v].cast<double>();
        weight += areas[v] * std::abs(contrast[v]);
        c.contrast += areas[v] * contrast[v];
      }
      // Judged by what stands above the threshold, as without the growth: the
      // growth joins and completes footprints, it never makes a component pass.
      double core_area = 0;
      for (const auto v : c.core) core_area += areas[v];
      if (core_area < options.min_area_mm2) continue;
      c.centroid /= weight;
      c.contrast /= c.area;
      c.strength = std::abs(c.contrast) / threshold;
      components.push_back(std::move(c));
    }
    contrasts[l] = std::move(contrast);
  }
  // One defect per place: components on different layers whose centroids lie
  // within the larger one's radius are the same defect seen at several depths.
  std::vector<Defect> defects;
  std::vector<char> merged(components.size(), 0);
  for (std::size_t i = 0; i < components.size(); ++i) {
    if (merged[i]) continue;
    Defect d;
    d.id = static_cast<int>(defects.size()) + 1;
    // The depth is the shallowest layer's; the place, size and core are taken on
    // the layer where the defect stands out most, since on a layer where it is
    // barely above the threshold only part of its footprint passes.
    const Component* shallowest = &components[i];
    const Component* strongest = &components[i];
    std::set<std::size_t> layer_set{components[i].layer};
    std::set<int> field_set;
    for (std::size_t j = i + 1; j < components.size(); ++j) {
      if (merged[j] || components[j].layer == components[i].layer) continue;
      const double radius = std::sqrt(std::max(components[i].area, components[j].area) / M_PI);
      if ((components[j].centroid - components[i].centroid).norm() > radius) continue;
      merged[j] = 1;
      layer_set.insert(components[j].layer);
      if (components[j].layer < shallowest->layer) shallowest = &components[j];
      if (components[j].strength > strongest->strength) strongest = &components[j];
    }
    d.centroid_in_part = strongest->centroid;
    d.area_mm2 = strongest->area;
    d.equivalent_diameter_mm = 2 * std::sqrt(strongest->area / M_PI);
    for (const auto v : strongest->vertices) {
      d.bounds.extend(mesh.vertices[v].cast<double>());
      if (model.source_field()[v] >= 0) field_set.insert(model.source_field()[v]);
    }
    d.depth_layer = shallowest->layer;
    d.depth_mm = layers[shallowest->layer].depth_mm;
    d.contrast_rad = shallowest->contrast;
    d.layers.assign(layer_set.begin(), layer_set.end());
    d.fields.assign(field_set.begin(), field_set.end());
    for (std::size_t l = 0; l < layers.size(); ++l) {
      std::vector<float> values;
      if (!contrasts[l].empty()) {
        for (const auto v : strongest->core) {
          if (std::isfinite(contrasts[l][v])) values.push_back(contrasts[l][v]);
        }
      }
      if (values.empty()) {
        d.core_contrast_rad.push_back(kNaN);
        continue;
      }
      std::sort(values.begin(), values.end(), [](float a, float b) { return std::abs(a) > std::abs(b); });
      const std::size_t quarter = std::max<std::size_t>(1, values.size() / 4);
      double sum = 0;
      for (std::size_t k = 0; k < quarter; ++k) sum += values[k];
      d.core_contrast_rad.push_back(sum / static_cast<double>(quarter));
    }
    // The edge where the contrast is half the core's: on a wide defect's straight
    // edge the thermal wave's contrast is half its value inside, however far the
    // heat spreads (the 3D solution's symmetry about the edge, to first order), so
    // the half level is the edge itself, not the footprint's blurred fringe.
    const double core = d.core_contrast_rad[strongest->layer];
    if (std::isfinite(core) && core != 0) {
      std::vector<float> oriented(contrasts[strongest->layer].size());
      const float sign = core > 0 ? 1.0f : -1.0f;
      for (std::size_t v = 0; v < oriented.size(); ++v) oriented[v] = sign * contrasts[strongest->layer][v];
      d.outline_in_part = simplify_closed_polyline(level_contour(mesh, strongest->vertices, oriented, std::abs(core) / 2),
                                                   kOutlineToleranceMm);
      // The area a closed polyline on a gently curved surface encloses: half the norm
      // of the sum of its edges' cross products (Newell's normal).
      Eigen::Vector3d twice_area = Eigen::Vector3d::Zero();
      for (std::size_t k = 0; k < d.outline_in_part.size(); ++k) {
        twice_area += d.outline_in_part[k].cross(d.outline_in_part[(k + 1) % d.outline_in_part.size()]);
      }
      d.outline_diameter_mm = 2 * std::sqrt(twice_area.norm() / 2 / M_PI);
    }
    defects.push_back(std::move(d));
  }
  return defects;
}

}  // namespace thermocell
