#include "controller/reconstruction.hpp"

#include <boost/asio/post.hpp>

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <chrono>
#include <cstring>
#include <fstream>
#include <limits>

#include "core/logging.hpp"
#include "controller/job_store.hpp"
#include "reconstruction/field_io.hpp"
#include "reconstruction/model_export.hpp"

namespace thermocell::controller {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// A field whose PnP residual is above this did not find its spots right: the robot
// pose is kept instead (the spot detector's figure is ~0.1-0.3 px, the thesis ~1 px).
constexpr double kMaxPnpRmsPx = 3.0;

json read_json(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error(file.string() + ": cannot open");
  try {
    return json::parse(in);
  } catch (const json::exception& e) {
    throw std::runtime_error(file.string() + ": " + e.what());
  }
}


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

MappingError mapping_error(const Rigid3d& cam_from_part_a, const Rigid3d& cam_from_part_b,
                           const std::vector<Eigen::Vector3d>& points_in_part) {
  MappingError out;
  if (points_in_part.empty()) return out;
  const Rigid3d part_from_b = cam_from_part_b.inverse();
  const Eigen::Vector3d normal = cam_from_part_a.rotation().conjugate() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d origin_b = part_from_b.translation();
  for (const auto& p : points_in_part) {
    const Eigen::Vector3d ray_in_cam = (cam_from_part_a * p).normalized();
    const Eigen::Vector3d ray = part_from_b.rotation() * ray_in_cam;
    const double along = normal.dot(p - origin_b) / normal.dot(ray);
    const double d = (origin_b + along * ray - p).norm();
    out.mean_mm += d / static_cast<double>(points_in_part.size());
    out.max_mm = std::max(out.max_mm, d);
  }
  return out;
}

Reconstruction::Reconstruction(const config::PlanConfig& plan, Mesh mesh, CameraIntrinsics intrinsics, int threads)
    : plan_(plan),
      mesh_(std::move(mesh)),
      index_(mesh_),
      intrinsics_(std::move(intrinsics)),
      frequencies_([&] {
        std::vector<double> f;
        for (const auto& step : plan.lockin) f.push_back(step.frequency_hz);
        return f;
      }()),
      model_(mesh_, frequencies_, StitchPolicy::BestView),
      pool_(static_cast<std::size_t>(std::max(1, threads))) {}

Reconstruction::~Reconstruction() { pool_.join(); }

void Reconstruction::add_field(const fs::path& field_dir) {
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

std::size_t Reconstruction::fields_reconstructed() const {
  const std::lock_guard lock(mutex_);
  return fields_.size();
}

void Reconstruction::reconstruct(const fs::path& dir) {
  const auto start = std::chrono::steady_clock::now();
  const auto log = logging::get("reconstruction");
  FieldReconstruction r;
  try {
    const json robot = read_json(dir / "robot_pose.json");
    r.field_id = robot.at("field_id").get<int>();
    r.cam_from_part_robot = matrix_from_json(robot.at("cam_from_part"));
    std::vector<PnpCorrespondence> correspondences;
    std::vector<Eigen::Vector3d> reference_points;
    const json spots = read_json(dir / "spots.json");
    for (const json& s : spots.at("spots")) {
      const Eigen::Vector3d p(s.at("point_mm").at(0).get<double>(), s.at("point_mm").at(1).get<double>(),
                              s.at("point_mm").at(2).get<double>());
      reference_points.push_back(p);
      ++r.spots_total;
      if (!s.at("found").get<bool>()) continue;
      ++r.spots_found;
      correspondences.push_back({s.at("index").get<int>(), p,
                                 Eigen::Vector2d(s.at("pixel").at(0).get<double>(), s.at("pixel").at(1).get<double>())});
    }
    if (correspondences.size() >= 4) {
      r.pnp = solve_pnp(intrinsics_, correspondences);
      if (r.pnp->ok) r.robot_vs_pnp = mapping_error(r.cam_from_part_robot, r.pnp->cam_from_part, reference_points);
    }
    r.method = config::PoseMethod::Robot;
    r.cam_from_part = r.cam_from_part_robot;
    const bool pnp_good = r.pnp && r.pnp->ok && r.pnp->rms_px <= kMaxPnpRmsPx;
    if (plan_.pose_method == config::PoseMethod::Pnp) {
      if (pnp_good) {
        r.method = config::PoseMethod::Pnp;
        r.cam_from_part = r.pnp->cam_from_part;
      } else {
        r.problem = !r.pnp ? "only " + std::to_string(correspondences.size()) + " spots found, PnP needs 4"
                    : !r.pnp->ok ? "PnP failed: " + r.pnp->failure
                                 : "PnP residual " + std::to_string(r.pnp->rms_px) + " px above " + std::to_string(kMaxPnpRmsPx);
        r.problem += "; the robot pose is used";
      }
    } else if (plan_.pose_method == config::PoseMethod::Hybrid) {
      if (correspondences.size() >= 3) {
        std::vector<Eigen::Vector3d> points;
        std::vector<Eigen::Vector2d> pixels;
        for (const auto& c : correspondences) {
          points.push_back(c.point_in_part);
          pixels.push_back(c.pixel);
        }
        const PoseRefinement refined = refine_pose(intrinsics_, points, pixels, r.cam_from_part_robot);
        if (refined.rms_px <= kMaxPnpRmsPx) {
          r.method = config::PoseMethod::Hybrid;
          r.cam_from_part = refined.cam_from_part;
        } else {
          r.problem = "the spots do not refine the robot pose (" + std::to_string(refined.rms_px) + " px); the robot pose is used";
        }
      } else {
        r.problem = "too few spots to refine the robot pose; the robot pose is used";
      }
    }
    // Where the mapping errors are measured: the laser points when there are any;
    // with the robot method no point is projected, and the plan's points (or, for a
    // field without any, the point under the image centre and four around it at
    // the standoff) stand in.
    if (reference_points.empty()) {
      for (const auto& f : plan_.fields) {
        if (f.id == r.field_id) reference_points = f.reference_points_in_part;
      }
    }
    if (reference_points.empty()) {
      const Rigid3d part_from_cam = r.cam_from_part_robot.inverse();
      double standoff = std::numeric_limits<double>::infinity();
      for (const auto& v : mesh_.vertices) standoff = std::min(standoff, (v.cast<double>() - part_from_cam.translation()).norm());
      for (const auto& [x, y] : {std::pair{0.0, 0.0}, {-0.15, -0.12}, {0.15, -0.12}, {-0.15, 0.12}, {0.15, 0.12}}) {
        reference_points.push_back(part_from_cam * Eigen::Vector3d(x * standoff, y * standoff, standoff));
      }
    }
    if (fs::exists(dir / "truth.json")) {
      const Rigid3d truth = matrix_from_json(read_json(dir / "truth.json").at("cam_from_part"));
      r.error_vs_truth = mapping_error(truth, r.cam_from_part, reference_points);
      r.robot_vs_truth = mapping_error(truth, r.cam_from_part_robot, reference_points);
    }

    const ViewCamera camera{intrinsics_, r.cam_from_part};
    json pose = pose_json(r.field_id, camera);
    const bool reconstructed_before = read_json(dir / "pose.json").contains("method");
    pose["method"] = std::string(config::to_string(r.method));
    pose["cam_from_part_robot"] = matrix_json(r.cam_from_part_robot);
    if (r.pnp && r.pnp->ok) {
      pose["pnp"] = {{"cam_from_part", matrix_json(r.pnp->cam_from_part)}, {"solver", std::string(to_string(r.pnp->method))},
                     {"rms_px", r.pnp->rms_px}, {"est_error_mm", r.pnp->est_error_mm}, {"outliers", r.pnp->outliers.size()}};
    }
    if (r.robot_vs_pnp) pose["robot_vs_pnp"] = to_json(*r.robot_vs_pnp);
    if (!r.problem.empty()) pose["problem"] = r.problem;
    // A resumed job leaves the fields it reconstructed before untouched: the same
    // inputs give the same pose.
    if (!reconstructed_before) write_atomically(dir / "pose.json", pose.dump(2) + "\n");

    FieldData data = read_field(dir);
    FieldProjector projector(mesh_, index_);
    const auto visible = projector.visible_vertices(camera);
    r.visible_vertices = visible.size();
    // Each field's phase is referenced to its own sound area (the median over the
    // part it sees): the phase reference of each lock-in run carries its own
    // timing error (tens of mrad per ms of lamp latency at 0.4 Hz), which would
    // otherwise show as a step at every field seam. The files keep the raw phase.
    for (LayerImages& layer : data.layers) {
      std::vector<float> samples;
      for (std::size_t i = 0; i < visible.size(); i += 7) {
        const float p = sample_bilinear(layer.phase, visible[i].u, visible[i].v);
        if (std::isfinite(p)) samples.push_back(p);
      }
      if (samples.empty()) continue;
      std::nth_element(samples.begin(), samples.begin() + static_cast<std::ptrdiff_t>(samples.size() / 2), samples.end());
      const float offset = samples[samples.size() / 2];
      r.phase_offset_rad.emplace_back(layer.frequency_hz, offset);
      cv::Mat referenced = layer.phase - offset;
      for (int y = 0; y < referenced.rows; ++y) {
        for (float& p : cv::Mat_<float>(referenced.row(y))) p = std::remainder(p, static_cast<float>(2 * M_PI));
      }
      layer.phase = referenced;
    }
    {
      const std::lock_guard lock(mutex_);
      model_.add_field(data, visible);
    }
    r.ok = true;
    log->info("field {}: {} pose{}, {} vertices textured", r.field_id, config::to_string(r.method),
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
}

void Reconstruction::finish(const fs::path& model_dir,
                            std::function<void(std::optional<ReconstructionSummary>, std::string)> done) {
  auto run = [this, model_dir, done = std::move(done)] {
    lower_worker_priority();
    build(model_dir, done);
  };
  const std::lock_guard lock(mutex_);
  if (pending_ == 0) {
    boost::asio::post(pool_, std::move(run));
  } else {
    after_last_ = std::move(run);
  }
}

void Reconstruction::build(const fs::path& model_dir,
                           const std::function<void(std::optional<ReconstructionSummary>, std::string)>& done) {
  const auto start = std::chrono::steady_clock::now();
  ReconstructionSummary summary;
  try {
    const std::lock_guard lock(mutex_);
    for (const auto& [id, f] : fields_) summary.fields.push_back(f);
    model_.finish();
    summary.layers = build_tomography(mesh_, model_, plan_.diffusivity_mm2_s);
    const auto areas = vertex_areas(mesh_);
    summary.defects = detect_defects(mesh_, vertex_adjacency(mesh_), areas, model_, summary.layers, {});
    summary.coverage = model_.coverage(areas);
    const ModelFiles files = write_model(model_dir, mesh_, model_, summary.layers);
    summary.files = files.layers;
    summary.files.push_back(files.vrml);
    summary.files.push_back(files.glb);
    summary.files.push_back(files.coverage);
    for (const auto& f : summary.files) sync_path(f);
    sync_path(model_dir);
  } catch (const std::exception& e) {
    done(std::nullopt, std::string("the model could not be built: ") + e.what());
    return;
  }
  summary.finish_seconds = seconds_since(start);
  done(std::move(summary), "");
}

}  // namespace thermocell::controller
