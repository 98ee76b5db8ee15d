#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "drivers/device.hpp"

namespace thermocell::drivers {

// A Mono16 frame as the stream delivers it; valid only during on_frame().
struct FrameView {
  const std::uint16_t* pixels = nullptr;
  int width = 0;
  int height = 0;
  std::size_t stride_px = 0;
  std::uint64_t frame_id = 0;            // GigE Vision block id, unwrapped
  std::uint64_t device_timestamp_ns = 0;
  Clock::time_point host_time;           // on the injected clock, offset and drift corrected
};

// Receives the stream on the camera's stream thread. It must not block: it feeds
// the lock-in accumulator or a bounded ring.
class FrameSink {
 public:
  virtual ~FrameSink() = default;
  virtual void on_frame(const FrameView& frame) = 0;
  // A lost, incomplete or out-of-order frame: the run is void, never silently patched.
  virtual void on_frame_lost(std::uint64_t expected_id, std::uint64_t got_id) = 0;
};

// A copy of a recent frame, for people to look at (the live page).
struct LiveFrame {
  int width = 0;
  int height = 0;
  std::vector<std::uint16_t> pixels;  // row-major Mono16
  std::uint64_t frame_id = 0;
};

struct StreamRequest {
  double frame_rate_hz = 0;
};

struct StreamStats {
  std::uint64_t frames = 0;
  std::uint64_t lost = 0;
  std::uint64_t incomplete = 0;  // not delivered whole (malformed ones included)
  std::uint64_t malformed = 0;   // whole, but not the configured size or pixel format
  std::uint64_t underruns = 0;
};

struct AveragedFrame {
  int width = 0;
  int height = 0;
  std::vector<float> pixels;  // row-major, width * height
  int frames = 0;
  Clock::time_point first;
  Clock::time_point last;
};

class Camera : public Device {
 public:
  virtual void start_stream(const StreamRequest& request, FrameSink& sink, Deadline deadline, Completion<> done) = 0;
  virtual void stop_stream(Deadline deadline, Completion<StreamStats> done) = 0;
  // N consecutive frames averaged, for laser spot detection.
  virtual void grab_average(int frames, Deadline deadline, Completion<AveragedFrame> done) = 0;
};

}  // namespace thermocell::drivers
