#pragma once

#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "drivers/camera.hpp"

// What the web server shows, handed over from the threads that know it: the cell's
// loop posts its status and job list, the reconstruction's workers the model as it
// grows, the camera's stream thread its newest frame. The web server runs on its
// own thread and only ever reads these snapshots, so no request can wait on the
// cell's loop or hold a lock the cell needs for longer than a pointer copy.
namespace thermocell::controller {

// The model of the running job as far as it is reconstructed (the 3D model
// growing field by field), colour-mapped on the workers as the job's model
// files are.
struct ModelPreview {
  std::string job;
  std::size_t fields = 0;  // reconstructed into it so far
  std::size_t vertices = 0;
  std::size_t triangles = 0;
  // Little-endian float32 x y z per vertex (mm, part coordinates), then uint32
  // indices, three per triangle. Shared by every preview of one job.
  std::shared_ptr<const std::string> mesh;
  struct Layer {
    double frequency_hz = 0;
    double depth_mm = 0;
    double range_deg = 0;  // the colours span -range..+range of phase contrast
    std::string rgb;       // 3 bytes per vertex, grey where no field has seen it yet
  };
  std::vector<Layer> layers;  // shallowest first
  // The last field reconstructed and its images: name ("amplitude_0.1 Hz") and PNG.
  int last_field = -1;
  std::vector<std::pair<std::string, std::string>> field_images;
};

class WebBoard {
 public:
  template <class T>
  class Slot {
   public:
    void set(std::shared_ptr<const T> value) {
      const std::lock_guard lock(mutex_);
      value_ = std::move(value);
      ++version_;
    }
    std::shared_ptr<const T> get() const {
      const std::lock_guard lock(mutex_);
      return value_;
    }
    // Bumped by every set: a WebSocket pushes only what changed.
    std::uint64_t version() const {
      const std::lock_guard lock(mutex_);
      return version_;
    }

   private:
    mutable std::mutex mutex_;
    std::shared_ptr<const T> value_;
    std::uint64_t version_ = 0;
  };

  Slot<std::string> status;  // CellController::status() as JSON
  Slot<std::string> jobs;    // the job store's list as JSON
  Slot<ModelPreview> preview;
  // Set once before the server starts; called on the server's thread.
  std::function<std::shared_ptr<const drivers::LiveFrame>()> live_frame;
};

}  // namespace thermocell::controller
