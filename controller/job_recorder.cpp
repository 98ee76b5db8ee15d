#include "controller/job_recorder.hpp"

#include <boost/asio/post.hpp>
#include <opencv2/core.hpp>

#include <fmt/format.h>

#include <filesystem>
#include <memory>

#include "core/logging.hpp"
#include "controller/report.hpp"
#include "controller/report_html.hpp"
#include "reconstruction/pipeline/field_io.hpp"
#include "reconstruction/geometry/frames.hpp"

namespace thermocell::controller {
using nlohmann::json;

StoreRecorder::StoreRecorder(Job& job, const Clock& clock, RecorderOptions options)
    : job_(job), clock_(clock), options_(std::move(options)) {
  if (options_.io != nullptr) storage_ = std::make_unique<boost::asio::thread_pool>(1);
  if (options_.reconstruction == nullptr) return;
  for (const int id : job_.completed_fields()) options_.reconstruction->add_field(job_.dir() / "fields" / std::to_string(id));
}

namespace {
RecorderOptions measurement_only(CameraIntrinsics intrinsics) {
  RecorderOptions o;
  o.intrinsics = std::move(intrinsics);
  return o;
}
}  // namespace

StoreRecorder::StoreRecorder(Job& job, const Clock& clock, CameraIntrinsics intrinsics)
    : StoreRecorder(job, clock, measurement_only(std::move(intrinsics))) {}

std::optional<Fault> free_space_problem(const std::filesystem::path& dir, double min_free_gb) {
  std::error_code ec;
  const std::filesystem::space_info space = std::filesystem::space(dir, ec);
  if (ec) return Fault{FaultSource::Storage, FaultStatus::DeviceFault, dir.string() + ": free space unknown: " + ec.message()};
  const double free_gb = static_cast<double>(space.available) / 1e9;
  if (free_gb >= min_free_gb) return std::nullopt;
  return Fault{FaultSource::Storage, FaultStatus::Refused,
               fmt::format("{:.2f} GB free in {}, below storage.min_free_gb {:.2f} GB: free space, then Unhold or resume",
                           free_gb, dir.string(), min_free_gb)};
}

void StoreRecorder::event(const sequencer::JobEvent& event) {
  job_.record(to_string(event.kind), clock_.now(), event_record(event));
}

namespace {

// One field's folder, owned by its write: the write may outlive the field runner's
// result and, on a storage thread, must not share it.
struct FieldFiles {
  std::filesystem::path dir;
  FieldData data;
  std::vector<SpotRecord> spots;
  RobotPoseRecord robot;
  std::optional<Rigid3d> truth;
};

// Writes and syncs every file of the field; the error, or "".
std::string write_files(const FieldFiles& f) {
  try {
    write_field(f.dir, f.data);
    write_spots(f.dir, f.data.field_id, f.spots);
    write_robot_pose(f.dir, f.robot);
    if (f.truth) write_truth(f.dir, f.data.field_id, *f.truth);
    return "";
  } catch (const std::exception& e) {
    return e.what();
  }
}

}  // namespace

void StoreRecorder::persist(const sequencer::FieldResult& field, drivers::Completion<> done) {
  auto files = std::make_shared<FieldFiles>();
  json summary;
  try {
    files->dir = job_.field_dir(field.field_id);
    files->data.field_id = field.field_id;
    files->data.camera = ViewCamera{options_.intrinsics, field.base_from_cam_robot.inverse()};
    json lockin = json::array();
    for (const auto& outcome : field.lockin) {
      const LockInResult& r = outcome.result;
      LayerImages layer;
      layer.frequency_hz = outcome.step.frequency_hz;
      layer.amplitude = cv::Mat(r.height, r.width, CV_32FC1, const_cast<float*>(r.amplitude.data())).clone();
      layer.phase = cv::Mat(r.height, r.width, CV_32FC1, const_cast<float*>(r.phase.data())).clone();
      files->data.layers.push_back(std::move(layer));
      lockin.push_back({{"frequency_hz", outcome.step.frequency_hz},
                        {"phase_reference_s", to_seconds(outcome.phase_reference)},
                        {"frames_used", r.stats.frames_used},
                        {"frames_lost", outcome.stream.lost + outcome.stream.incomplete},
                        {"standstill_max_mm", outcome.standstill.max_translation_mm}});
    }
    int found = 0;
    for (const auto& o : field.spots) {
      SpotRecord r{o.index, o.point_in_part, o.predicted_px, o.detection.found, {}, 0, 0, ""};
      if (o.detection.found) {
        ++found;
        r.pixel = o.detection.spot.pixel;
        r.ncc = o.detection.spot.ncc;
        r.peak_snr = o.detection.spot.peak_snr;
      } else {
        r.reason = o.detection.reason;
      }
      files->spots.push_back(std::move(r));
    }
    files->robot = {field.field_id, field.base_from_cam_robot.inverse(), field.move.base_from_tool_actual,
                    to_seconds(field.move.in_position_at)};
    // The simulator's truth is read here, on the loop, where the simulator lives.
    if (options_.true_cam_from_part) files->truth = options_.true_cam_from_part(field);
    summary = {{"spots_found", found}, {"spots", field.spots.size()}, {"lockin", lockin}};
  } catch (const std::exception& e) {
    done(Fault{FaultSource::Storage, FaultStatus::DeviceFault, "field " + std::to_string(field.field_id) + " not stored: " + e.what()});
    return;
  }
  // Only once its files are synced is a field complete in the journal, on the loop.
  auto complete = [this, files, summary = std::move(summary)](std::string error, drivers::Completion<> reply) {
    const int id = files->data.field_id;
    if (error.empty()) {
      try {
        job_.field_complete(id, clock_.now(), summary);
      } catch (const std::exception& e) {
        error = e.what();
      }
    }
    if (!error.empty()) {
      reply(Fault{FaultSource::Storage, FaultStatus::DeviceFault, "field " + std::to_string(id) + " not stored: " + error});
      return;
    }
    if (options_.reconstruction != nullptr) options_.reconstruction->add_field(files->dir);
    reply(drivers::Done{});
  };
  if (options_.io == nullptr) {
    complete(write_files(*files), std::move(done));
    return;
  }
  // Off the loop: two TIFFs per frequency, each synced, took over 300 ms on a loaded
  // host, long enough for the PLC heartbeat check and the status requests to stall.
  boost::asio::post(*storage_, [files, complete = std::move(complete), done = std::move(done), io = options_.io,
                                alive = std::weak_ptr<char>(alive_)]() mutable {
    std::string error = write_files(*files);
    boost::asio::post(*io, [alive, error = std::move(error), complete = std::move(complete), done = std::move(done)]() mutable {
      // A recorder gone (its job given up for a new one) takes no more records.
      if (alive.lock()) complete(error, std::move(done));
    });
  });
}

void StoreRecorder::finish(drivers::Completion<> done) {
  job_.record("measured", clock_.now(), {{"fields", job_.completed_fields().size()}});
  if (options_.reconstruction == nullptr) {
    done(drivers::Done{});
    return;
  }
  // Everything the report needs from the loop's side is taken here, on the loop, and
  // owned by the build's completion: after a Completing timeout a new job replaces
  // this recorder, its job and the controller's plan while the build still runs.
  struct Owned {
    std::optional<config::PlanConfig> plan;
    ReportInputs inputs;
  };
  auto owned = std::make_shared<Owned>();
  if (options_.plan != nullptr) owned->plan = *options_.plan;
  owned->inputs.plan = owned->plan ? &*owned->plan : nullptr;
  owned->inputs.journal = job_.records();
  if (options_.device_statistics) owned->inputs.devices = options_.device_statistics();
  if (options_.setup) owned->inputs.setup = options_.setup();
  owned->inputs.truth = options_.truth;
  boost::asio::io_context& io = *options_.io;
  logging::get("controller")->info("job {}: measurement complete, waiting for the reconstruction of the last fields", job_.id());
  options_.reconstruction->finish(
      job_.dir() / "model", [this, owned, &io, job_dir = job_.dir(), report_file = job_.dir() / "report.json", started = started_,
                             three_js = options_.three_js, report_pdf = options_.report_pdf, job_id = job_.id(),
                             alive = std::weak_ptr<char>(alive_), done = std::move(done)](std::optional<ReconstructionSummary> summary,
                                                                                         std::optional<Fault> failure) {
        // On a reconstruction worker: nothing of the recorder's is touched here.
        int defects = 0;
        if (summary) {
          json report;
          try {
            owned->inputs.reconstruction = &*summary;
            owned->inputs.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
            report = build_report(owned->inputs);
            defects = static_cast<int>(report["defects"].size());
          } catch (const std::exception& e) {
            failure = Fault{FaultSource::Reconstruction, FaultStatus::DeviceFault, std::string("the report could not be built: ") + e.what()};
          }
          try {
            if (!failure) write_atomically(report_file, report.dump(2) + "\n");
          } catch (const std::exception& e) {
            failure = Fault{FaultSource::Storage, FaultStatus::DeviceFault, std::string("report.json not written: ") + e.what()};
          }
          try {
            if (!failure) write_report_html(report, job_dir, three_js);
          } catch (const std::exception& e) {
            failure = Fault{FaultSource::Storage, FaultStatus::DeviceFault, std::string("report.html not written: ") + e.what()};
          }
        }
        const bool print = summary && !failure && report_pdf;
        boost::asio::post(io, [this, alive, failure, defects, done] {
          // A recorder given up for a new job: its job stays resumable, the new one goes on.
          if (!alive.lock()) return;
          if (failure) {
            done(*failure);
            return;
          }
          defects_reported_ = defects;
          job_.record("report", clock_.now(), {{"defects", defects}, {"file", "report.json"}});
          done(drivers::Done{});
        });
        // After the job is Complete: printing takes seconds, and the PDF is a copy of
        // report.html, which is already there. Still on the worker, so that the loop
        // never waits for the browser.
        if (print) {
          const auto log = logging::get("controller");
          if (const auto problem = print_report_pdf(job_dir / "report.html", job_dir / "report.pdf")) {
            log->error("job {}: report.pdf not made: {}; report.html and report.json are complete", job_id, *problem);
          } else {
            log->info("job {}: report.pdf written", job_id);
          }
        }
      });
}

}  // namespace thermocell::controller
