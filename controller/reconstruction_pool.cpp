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
#include "reconstruction/pipeline/field_io.hpp"
#include "reconstruction/model/image_png.hpp"
#include "reconstruction/model/model_export.hpp"
#include "reconstruction/model/thermal.hpp"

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

}  // namespace

ReconstructionPool::ReconstructionPool(PipelineSettings settings, std::function<Mesh()> make_mesh, CameraIntrinsics intrinsics,
                                       int threads, std::function<void(const std::string&)> on_mesh_failure)
    : diffusivity_mm2_s_(settings.laminate.diffusivity_mm2_s),
      frequencies_(settings.frequencies_hz),
      pool_(static_cast<std::size_t>(std::max(1, threads))) {
  settings.write_poses = true;
  auto built = std::make_shared<std::promise<void>>();
  pipeline_ready_ = built->get_future().share();
  boost::asio::post(pool_, [this, built, settings = std::move(settings), intrinsics = std::move(intrinsics),
                            make_mesh = std::move(make_mesh), on_mesh_failure = std::move(on_mesh_failure)]() mutable {
    lower_worker_priority();
    std::string stage = "the part could not be meshed: ";
    try {
      Mesh mesh = make_mesh();
      stage = "the reconstruction could not be set up: ";
      pipeline_ = std::make_unique<ReconstructionPipeline>(std::move(mesh), std::move(intrinsics), std::move(settings));
      built->set_value();
    } catch (const std::exception& e) {
      const std::string reason = stage + e.what();
      logging::get("reconstruction")->error("{}; the fields are measured and kept, no model can be built", reason);
      built->set_exception(std::make_exception_ptr(std::runtime_error(reason)));
      if (on_mesh_failure) on_mesh_failure(reason);
    }
  });
}

ReconstructionPipeline& ReconstructionPool::pipeline() {
  pipeline_ready_.get();
  return *pipeline_;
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
  if (pipeline_ready_.wait_for(std::chrono::seconds(0)) != std::future_status::ready) return false;  // still meshing
  return pending_ == 0 && !building_;
}

void ReconstructionPool::reconstruct(const fs::path& dir) {
  ReconstructionPipeline* part = nullptr;
  try {
    part = &pipeline();
  } catch (const std::exception& e) {
    // The mesh failed: on_mesh_failure has said so, and the field stays measured in its folder.
    logging::get("reconstruction")->error("{}: not reconstructed: {}", dir.string(), e.what());
    return;
  }
  // The live page's copy of the model, taken under the pipeline's lock.
  FieldData field;
  std::vector<std::vector<float>> phases;
  std::size_t fields_in = 0;
  ReconstructionPipeline::Stitched copy;
  if (preview_sink_) {
    copy = [&](const TexturedModel& model, const FieldData& data) {
      field = data;
      for (const TextureLayer& layer : model.layers()) phases.push_back(layer.phase);
      fields_in = ++preview_fields_;
    };
  }
  const FieldReconstruction r = part->add_field(dir, copy);
  reconstructed_.store(part->fields_reconstructed(), std::memory_order_relaxed);
  if (!r.ok || !preview_sink_ || fields_in == 0) return;
  try {
    publish_preview(field, std::move(phases), fields_in);
  } catch (const std::exception& e) {
    // The live page misses one update; the field and the job's model are unaffected.
    logging::get("reconstruction")->warn("field {}: no live preview: {}", field.field_id, e.what());
  }
}

void ReconstructionPool::publish_preview(const FieldData& field, std::vector<std::vector<float>> phases, std::size_t fields_in) {
  const Mesh& mesh = pipeline().mesh();
  auto preview = std::make_shared<ModelPreview>();
  preview->job = preview_job_;
  preview->vertices = mesh.vertices.size();
  preview->triangles = mesh.triangles.size();
  preview->last_field = field.field_id;
  for (std::size_t l = 0; l < phases.size(); ++l) {
    const ContrastColoring coloring = color_by_contrast(mesh, phases[l]);
    ModelPreview::Layer layer;
    layer.frequency_hz = frequencies_[l];
    layer.depth_mm = thermal_diffusion_length_mm(diffusivity_mm2_s_, frequencies_[l]);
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
  ReconstructionSummary summary;
  std::optional<Fault> failure;
  try {
    ReconstructionPipeline& part = pipeline();
    summary = part.finish();
    try {
      part.write_model(model_dir, summary);
    } catch (const std::exception& e) {
      failure = Fault{FaultSource::Storage, FaultStatus::DeviceFault, std::string("the model was not written: ") + e.what()};
    }
  } catch (const std::exception& e) {
    failure = Fault{FaultSource::Reconstruction, FaultStatus::DeviceFault, std::string("the model could not be built: ") + e.what()};
  }
  if (failure) {
    done(std::nullopt, failure);
    return;
  }
  done(std::move(summary), std::nullopt);
}

}  // namespace thermocell::controller
