#include "controller/reconstruction_pool.hpp"

#include <boost/asio/post.hpp>

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <chrono>
#include <cstring>

#include "core/logging.hpp"
#include "controller/job_store.hpp"
#include "reconstruction/field_io.hpp"
#include "reconstruction/image_png.hpp"
#include "reconstruction/model_export.hpp"
#include "reconstruction/thermal.hpp"

namespace thermocell::controller {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// Reconstruction must never take the CPU from acquisition (the camera's stream, the
// lock-in accumulation, RSI): its workers run at the lowest nice level. Linux
// applies setpriority to the calling thread alone when given its thread id.
void lower_worker_priority() {
  thread_local bool lowered = false;
  if (lowered) return;
  lowered = true;
  if (::setpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()), 19) != 0) {
    logging::get("reconstruction")->warn("cannot lower the worker's priority: {}", std::strerror(errno));
  }
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

json to_json(const MappingError& e) { return {{"mean_mm", e.mean_mm}, {"max_mm", e.max_mm}}; }

ReconstructionPool::ReconstructionPool(const config::PlanConfig& plan, std::function<Mesh()> make_mesh, CameraIntrinsics intrinsics,
                                       int threads, std::function<void(const std::string&)> on_mesh_failure)
    : plan_(plan),
      intrinsics_(std::move(intrinsics)),
      frequencies_([&] {
        std::vector<double> f;
        for (const auto& step : plan.lockin) f.push_back(step.frequency_hz);
        return f;
      }()),
      pool_(static_cast<std::size_t>(std::max(1, threads))) {
  auto built = std::make_shared<std::promise<void>>();
  surface_ready_ = built->get_future().share();
  boost::asio::post(pool_, [this, built, make_mesh = std::move(make_mesh), on_mesh_failure = std::move(on_mesh_failure)] {
    lower_worker_priority();
    try {
      surface_ = std::make_unique<Surface>(make_mesh(), frequencies_);
      built->set_value();
    } catch (const std::exception& e) {
      const std::string reason = std::string("the part could not be meshed: ") + e.what();
      logging::get("reconstruction")->error("{}; the fields are measured and kept, no model can be built", reason);
      built->set_exception(std::make_exception_ptr(std::runtime_error(reason)));
      if (on_mesh_failure) on_mesh_failure(reason);
    }
  });
}

ReconstructionPool::Surface& ReconstructionPool::surface() {
  surface_ready_.get();
  return *surface_;
}

ReconstructionPool::~ReconstructionPool() { pool_.join(); }

void ReconstructionPool::add_field(const fs::path& field_dir) {
  {
    const std::lock_guard lock(mutex_);
    ++pending_;
  }
  boost::asio::post(pool_, [this, field_dir] {
    lower_worker_priority();
    reconstruct(field_dir);
    std::function<void()> next;
    {
      const std::lock_guard lock(mutex_);
      if (--pending_ == 0) next = std::exchange(after_last_, nullptr);
    }
    if (next) next();
  });
}

bool ReconstructionPool::idle() const {
  if (surface_ready_.wait_for(std::chrono::seconds(0)) != std::future_status::ready) return false;  // still meshing
  return pending_ == 0 && !building_;
}

// One field, read back from its folder: the pose the plan asks for (or the robot's,
// saying why), pose.json, and the field's images on the part.
void ReconstructionPool::reconstruct(const fs::path& dir) {
  const auto start = std::chrono::steady_clock::now();
  const auto log = logging::get("reconstruction");
  FieldReconstruction r;
  try {
    const RobotPoseRecord robot = read_robot_pose(dir);
    r.field_id = robot.field_id;
    r.cam_from_part_robot = robot.cam_from_part;
    std::vector<PnpCorrespondence> correspondences;
    std::vector<Eigen::Vector3d> reference_points;
    for (const SpotRecord& s : read_spots(dir)) {
      reference_points.push_back(s.point_in_part);
      ++r.spots_total;
      if (!s.found) continue;
      ++r.spots_found;
      correspondences.push_back({s.index, s.point_in_part, s.pixel});
    }
    PoseSelection chosen = select_pose(plan_.pose_method, intrinsics_, r.cam_from_part_robot, correspondences, reference_points);
    r.method = chosen.method;
    r.cam_from_part = chosen.cam_from_part;
    r.pnp = std::move(chosen.pnp);
    r.robot_vs_pnp = chosen.robot_vs_pnp;
    r.problem = std::move(chosen.problem);
    // With the robot method no point is projected: the plan's points stand in.
    if (reference_points.empty()) {
      for (const auto& f : plan_.fields) {
        if (f.id == r.field_id) reference_points = f.reference_points_in_part;
      }
    }
    reference_points = evaluation_points(reference_points, surface().mesh, r.cam_from_part_robot);
    if (const auto truth = read_truth(dir)) {
      r.error_vs_truth = mapping_error(*truth, r.cam_from_part, reference_points);
      r.robot_vs_truth = mapping_error(*truth, r.cam_from_part_robot, reference_points);
    }
    const ViewCamera camera{intrinsics_, r.cam_from_part};
    // A resumed job leaves the fields it reconstructed before untouched: the same
    // inputs give the same pose.
    if (!pose_reconstructed(dir)) write_pose(dir, pose_document(r, camera));
    texture(dir, camera, r);
    log->info("field {}: {} pose{}, {} vertices textured", r.field_id, to_string(r.method),
              r.pnp && r.pnp->ok ? fmt::format(" (PnP {:.2f} px, est. {:.2f} mm)", r.pnp->rms_px, r.pnp->est_error_mm) : "",
              r.visible_vertices);
    if (!r.problem.empty()) log->warn("field {}: {}", r.field_id, r.problem);
  } catch (const std::exception& e) {
    r.ok = false;
    r.problem = e.what();
    log->error("{}: not reconstructed: {}; its measured data stays in the folder", dir.string(), e.what());
    if (r.field_id == 0) {
      try {
        r.field_id = std::stoi(dir.filename().string());
      } catch (const std::exception&) {
        r.field_id = -1;
      }
    }
  }
  r.seconds = seconds_since(start);
  const std::lock_guard lock(mutex_);
  fields_[r.field_id] = std::move(r);
  reconstructed_.store(fields_.size(), std::memory_order_relaxed);
}

json ReconstructionPool::pose_document(const FieldReconstruction& r, const ViewCamera& camera) {
  json pose = pose_json(r.field_id, camera);
  pose["method"] = std::string(to_string(r.method));
  pose["cam_from_part_robot"] = matrix_json(r.cam_from_part_robot);
  if (r.pnp && r.pnp->ok) {
    pose["pnp"] = {{"cam_from_part", matrix_json(r.pnp->cam_from_part)}, {"solver", std::string(to_string(r.pnp->method))},
                   {"rms_px", r.pnp->rms_px}, {"est_error_mm", r.pnp->est_error_mm}, {"outliers", r.pnp->outliers.size()}};
  }
  if (r.robot_vs_pnp) pose["robot_vs_pnp"] = to_json(*r.robot_vs_pnp);
  if (!r.problem.empty()) pose["problem"] = r.problem;
  return pose;
}

void ReconstructionPool::texture(const fs::path& dir, const ViewCamera& camera, FieldReconstruction& r) {
  FieldData data = read_field(dir);
  r.unmodulated_pixels = repair_unmodulated_pixels(data);
  Surface& part = surface();
  FieldProjector projector(part.mesh, part.index);
  const auto visible = projector.visible_vertices(camera);
  r.visible_vertices = visible.size();
  // Stitched with each field's phase referred to its own sound area; the files keep the raw phase.
  for (LayerImages& layer : data.layers) {
    if (const auto offset = reference_phase(layer.phase, visible)) r.phase_offset_rad.emplace_back(layer.frequency_hz, *offset);
  }
  std::vector<std::vector<float>> phases;
  std::size_t fields_in = 0;
  {
    const std::lock_guard lock(mutex_);
    part.model.add_field(data, visible);
    if (preview_sink_) {
      for (const TextureLayer& layer : part.model.layers()) phases.push_back(layer.phase);
      fields_in = ++preview_fields_;
    }
  }
  r.ok = true;
  if (preview_sink_) {
    try {
      publish_preview(data, std::move(phases), fields_in);
    } catch (const std::exception& e) {
      // The live page misses one update; the field and the job's model are unaffected.
      logging::get("reconstruction")->warn("field {}: no live preview: {}", data.field_id, e.what());
    }
  }
}

void ReconstructionPool::publish_preview(const FieldData& field, std::vector<std::vector<float>> phases, std::size_t fields_in) {
  const Mesh& mesh = surface().mesh;
  auto preview = std::make_shared<ModelPreview>();
  preview->job = preview_job_;
  preview->vertices = mesh.vertices.size();
  preview->triangles = mesh.triangles.size();
  preview->last_field = field.field_id;
  for (std::size_t l = 0; l < phases.size(); ++l) {
    const ContrastColoring coloring = color_by_contrast(mesh, phases[l]);
    ModelPreview::Layer layer;
    layer.frequency_hz = frequencies_[l];
    layer.depth_mm = thermal_diffusion_length_mm(plan_.diffusivity_mm2_s, frequencies_[l]);
    layer.range_deg = coloring.map.max;
    layer.rgb.reserve(coloring.colors.size() * 3);
    for (const Rgb& c : coloring.colors) layer.rgb.append(reinterpret_cast<const char*>(c.data()), 3);
    preview->layers.push_back(std::move(layer));
  }
  std::sort(preview->layers.begin(), preview->layers.end(), [](const auto& a, const auto& b) { return a.depth_mm < b.depth_mm; });
  for (const LayerImages& images : field.layers) {
    const std::string f = frequency_name(images.frequency_hz) + " Hz";
    preview->field_images.emplace_back("amplitude " + f, color_png(images.amplitude, percentile_colors(images.amplitude)));
    cv::Mat phase = images.phase.clone();
    const ColorMap phase_colors = centred_phase_colors(phase);
    preview->field_images.emplace_back("phase " + f, color_png(phase, phase_colors));
  }
  const std::lock_guard lock(preview_mutex_);
  // Two workers colour their copies at once: the one taken later may finish first,
  // and the earlier one must not replace it.
  if (fields_in < published_fields_) return;
  published_fields_ = fields_in;
  preview->fields = fields_in;
  if (!preview_mesh_) {
    std::string bytes;
    bytes.reserve(mesh.vertices.size() * 12 + mesh.triangles.size() * 12);
    for (const auto& v : mesh.vertices) bytes.append(reinterpret_cast<const char*>(v.data()), 12);
    for (const auto& t : mesh.triangles) bytes.append(reinterpret_cast<const char*>(t.data()), 12);
    preview_mesh_ = std::make_shared<const std::string>(std::move(bytes));
  }
  preview->mesh = preview_mesh_;
  preview_sink_(std::move(preview));
}

void ReconstructionPool::finish(const fs::path& model_dir,
                            BuildDone done) {
  auto run = [this, model_dir, done = std::move(done)] {
    lower_worker_priority();
    build(model_dir, done);
    building_ = false;
  };
  const std::lock_guard lock(mutex_);
  building_ = true;
  if (pending_ == 0) {
    boost::asio::post(pool_, std::move(run));
  } else {
    after_last_ = std::move(run);
  }
}

void ReconstructionPool::build(const fs::path& model_dir, const BuildDone& done) {
  const auto start = std::chrono::steady_clock::now();
  ReconstructionSummary summary;
  std::optional<Fault> failure;
  {
    const std::lock_guard lock(mutex_);
    try {
      Surface& part = surface();
      for (const auto& [id, f] : fields_) summary.fields.push_back(f);
      part.model.finish();
      summary.layers = build_tomography(part.mesh, part.model, plan_.diffusivity_mm2_s);
      const auto areas = vertex_areas(part.mesh);
      summary.defects = detect_defects(part.mesh, vertex_adjacency(part.mesh), areas, part.model, summary.layers, {},
                                       &summary.layer_threshold_rad);
      summary.coverage = part.model.coverage(areas);
      if (!projectors_.empty()) {
        const ReachModel reach(part.mesh);
        for (const Defect& d : summary.defects) {
          const FigureReach r = figure_reach(reach, projectors_, d.outline_in_part);
          summary.outline_reach.push_back({r.site ? projectors_[*r.site].name : "", r.problem});
        }
      }
      try {
        const ModelFiles files = write_model(model_dir, part.mesh, part.model, summary.layers, plan_.overlays, summary.defects);
        summary.files = files.layers;
        summary.files.insert(summary.files.end(), files.overviews.begin(), files.overviews.end());
        summary.legends = files.legends;
        summary.files.push_back(files.vrml);
        summary.files.push_back(files.glb);
        summary.files.push_back(files.coverage);  // each file and its folder entry synced by write_atomically
      } catch (const std::exception& e) {
        failure = Fault{FaultSource::Storage, FaultStatus::DeviceFault, std::string("the model was not written: ") + e.what()};
      }
    } catch (const std::exception& e) {
      failure = Fault{FaultSource::Reconstruction, FaultStatus::DeviceFault, std::string("the model could not be built: ") + e.what()};
    }
  }
  // Outside the lock: `done` builds and writes the report.
  if (failure) {
    done(std::nullopt, failure);
    return;
  }
  summary.finish_seconds = seconds_since(start);
  done(std::move(summary), std::nullopt);
}

}  // namespace thermocell::controller
