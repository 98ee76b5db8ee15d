#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

// Lock-in demodulation of a streamed frame sequence (ARCHITECTURE.md "Lock-in
// phase convention"): each pixel is fitted by least squares with
//   T(t) = offset + drift (t - t_mid) + A cos(2 pi f (t - t0) - phi)
// at the actual frame timestamps, so jittered frames, a non-integer number of
// periods and the surface warming up during the record do not bias A or phi.
// The design vector depends on t only, so the normal matrix is shared and each
// pixel keeps five sums; frames are never stored beyond a short batch.
namespace thermocell {

struct LockInSettings {
  int width = 0, height = 0;
  double frequency_hz = 0;
  double phase_reference_s = 0;  // t0: the lamp excitation's zero phase, on the frames' clock
  int transient_periods = 0;     // frames before t0 + transient / f are discarded
  // Frames in [t0 + K / f, t0 + (K + N) / f) are demodulated; N need not be whole
  // (plans use whole periods, recorded data may not).
  double measurement_periods = 0;
};

struct LockInStats {
  int frames_used = 0;
  int frames_discarded = 0;  // transient and after the window
  double frames_per_period = 0;
  double mean_interval_s = 0;
  double interval_jitter_rms_s = 0;  // RMS deviation of the frame intervals from their mean
  double max_interval_s = 0;
  double covered_periods = 0;        // of the measurement window, by the frames used
  int gaps = 0;                      // frame-id jumps
};

struct LockInResult {
  bool valid = false;
  std::string invalid_reason;  // why the record cannot be trusted; the images are still filled when possible
  int width = 0;
  int height = 0;
  // Row-major, width * height, 32-bit float.
  std::vector<float> amplitude;  // counts
  std::vector<float> phase;      // rad, lag positive, in (-pi, pi]
  std::vector<float> offset;     // counts at the middle of the window
  std::vector<float> drift;      // counts per second
  std::vector<float> noise;      // residual RMS, counts
  std::vector<float> snr;        // amplitude over its standard deviation noise * sqrt(2 / N)
  LockInStats stats;
};

class LockInDemodulator {
 public:
  static constexpr double kMinFramesPerPeriod = 10;
  // An interval longer than this many mean intervals is a frame missing (lockin.cpp).
  static constexpr double kMaxIntervalRatio = 1.75;
  // Frames buffered before their sums are folded into the per-pixel accumulators;
  // this is what keeps the accumulation near memory speed.
  static constexpr int kBatchFrames = 32;
  // The batch is stored in runs of kRunPixels consecutive pixels, each run holding
  // its pixels of every buffered frame; sums are accumulated kBlockPixels at a time
  // (lockin.cpp accumulate_batch).
  static constexpr std::size_t kRunPixels = 1024;
  static constexpr std::size_t kBlockPixels = 32;
  static_assert(kRunPixels % kBlockPixels == 0, "a run holds whole blocks");

  explicit LockInDemodulator(const LockInSettings& settings);

  const LockInSettings& settings() const { return settings_; }
  double window_start_s() const { return window_start_s_; }
  double window_end_s() const { return window_end_s_; }

  // One frame, `stride_px` pixels between rows, its id and its time in seconds on
  // the clock of the phase reference. Frames must come in time order.
  void add_frame(const std::uint16_t* pixels, std::size_t stride_px, std::uint64_t frame_id, double time_s);
  void add_frame(const float* pixels, std::size_t stride_px, std::uint64_t frame_id, double time_s);
  // The camera reported a lost frame: the record is void.
  void frame_lost(std::uint64_t expected_id, std::uint64_t got_id);
  // True once a frame at or after the window's end has arrived.
  bool window_complete() const { return complete_; }

  LockInResult finish();

 private:
  template <class Pixel>
  void add(const Pixel* pixels, std::size_t stride_px, std::uint64_t frame_id, double time_s);
  void flush_batch();
  void invalidate(const std::string& reason);

  LockInSettings settings_;
  double omega_ = 0;
  double window_start_s_ = 0;
  double window_end_s_ = 0;
  double window_mid_s_ = 0;
  std::size_t pixels_ = 0;
  std::size_t padded_pixels_ = 0;  // pixels_ rounded up to whole runs

  std::vector<float> reference_;  // first used frame, subtracted for float accuracy
  // kBatchFrames frames, run-major (run, frame, pixel in run): Mono16 frames stay
  // 2 bytes a pixel. The first frame fixes which one is used.
  std::vector<std::uint16_t> batch_mono16_;
  std::vector<float> batch_float_;
  std::vector<double> batch_design_;  // per buffered frame: tau, cos, sin
  int batch_count_ = 0;
  std::vector<double> sums_;        // five planes of one sum per pixel: v, v tau, v cos, v sin, v^2
  double normal_[4][4] = {};        // sum of x x^T, x = (1, tau, cos, sin)

  bool have_last_ = false;
  std::uint64_t last_id_ = 0;
  double last_time_s_ = 0;
  double first_used_s_ = 0;
  double last_used_s_ = 0;
  double interval_sum_ = 0;
  double interval_sum2_ = 0;
  int intervals_ = 0;
  bool complete_ = false;
  std::string invalid_;
  LockInStats stats_;
};

// The classic four-point method (Busse 1979): the record's frames averaged into
// four quarter-period buckets S1..S4 centred on 0, 90, 180, 270 deg of the
// excitation; A = sqrt((S1 - S3)^2 + (S2 - S4)^2) / 2 corrected for the quarter-
// period averaging, phi = atan2(S2 - S4, S1 - S3). For calibration images.
struct FourPointResult {
  std::vector<float> amplitude;
  std::vector<float> phase;
};
// `buckets`: the four averaged images, each width * height.
FourPointResult four_point(const std::vector<float>& s1, const std::vector<float>& s2, const std::vector<float>& s3,
                           const std::vector<float>& s4, bool quarter_period_averages);

// A plain DFT at f over frames taken as uniformly spaced at `frame_rate_hz`, with
// no drift or offset model: for comparison with the demodulator only.
struct DftResult {
  double amplitude = 0;
  double phase = 0;
};
DftResult plain_dft(const std::vector<double>& samples, double frequency_hz, double frame_rate_hz,
                    double first_frame_phase_rad);

// Wraps an angle to (-pi, pi].
double wrap_phase(double phase_rad);

}  // namespace thermocell
