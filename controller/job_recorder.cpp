#include "controller/job_recorder.hpp"

#include <opencv2/core.hpp>

#include "reconstruction/field_io.hpp"

namespace thermocell::controller {
using nlohmann::json;

StoreRecorder::StoreRecorder(Job& job, const Clock& clock, CameraIntrinsics intrinsics)
    : job_(job), clock_(clock), intrinsics_(std::move(intrinsics)) {}

void StoreRecorder::event(const std::string& name, const std::string& detail) {
  job_.record(name, clock_.now(), {{"detail", detail}});
}

void StoreRecorder::persist(const sequencer::FieldResult& field, drivers::Completion<> done) {
  try {
    const std::filesystem::path dir = job_.field_dir(field.field_id);
    FieldData data;
    data.field_id = field.field_id;
    data.camera = ViewCamera{intrinsics_, field.base_from_cam_robot.inverse()};
    json lockin = json::array();
    for (const auto& outcome : field.lockin) {
      const LockInResult& r = outcome.result;
      LayerImages layer;
      layer.frequency_hz = outcome.step.frequency_hz;
      // Views of the result's images: they are written below, while `field` lives.
      layer.amplitude = cv::Mat(r.height, r.width, CV_32FC1, const_cast<float*>(r.amplitude.data()));
      layer.phase = cv::Mat(r.height, r.width, CV_32FC1, const_cast<float*>(r.phase.data()));
      data.layers.push_back(std::move(layer));
      lockin.push_back({{"frequency_hz", outcome.step.frequency_hz},
                        {"phase_reference_s", to_seconds(outcome.phase_reference)},
                        {"frames_used", r.stats.frames_used},
                        {"frames_lost", outcome.stream.lost + outcome.stream.incomplete},
                        {"standstill_max_mm", outcome.standstill.max_translation_mm}});
    }
    write_field(dir, data);
    json spots = json::array();
    int found = 0;
    for (const auto& s : field.spots) {
      json o = {{"index", s.index},
                {"point_mm", {s.point_in_part.x(), s.point_in_part.y(), s.point_in_part.z()}},
                {"predicted_px", {s.predicted_px.x(), s.predicted_px.y()}},
                {"found", s.detection.found}};
      if (s.detection.found) {
        ++found;
        o["pixel"] = {s.detection.spot.pixel.x(), s.detection.spot.pixel.y()};
        o["ncc"] = s.detection.spot.ncc;
        o["peak_snr"] = s.detection.spot.peak_snr;
      } else {
        o["reason"] = s.detection.reason;
      }
      spots.push_back(std::move(o));
    }
    write_atomically(dir / "spots.json", json{{"field_id", field.field_id}, {"spots", spots}}.dump(2) + "\n");
    job_.field_complete(field.field_id, clock_.now(),
                        {{"pose_method", "robot"}, {"spots_found", found}, {"spots", field.spots.size()}, {"lockin", lockin}});
  } catch (const std::exception& e) {
    done(drivers::DeviceError{"storage", drivers::DeviceStatus::DeviceFault,
                              "field " + std::to_string(field.field_id) + " not stored: " + e.what()});
    return;
  }
  done(drivers::Done{});
}

void StoreRecorder::finish(drivers::Completion<> done) {
  // The 3D model and report.json come with the reconstruction (issue 9, not built):
  // the journal says the measurement is complete.
  job_.record("measured", clock_.now(), {{"fields", job_.completed_fields().size()}});
  done(drivers::Done{});
}

}  // namespace thermocell::controller
