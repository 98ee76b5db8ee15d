#include "reconstruction/lockin/lockin.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <type_traits>

namespace thermocell {

double wrap_phase(double phase) {
  double wrapped = std::remainder(phase, 2 * std::numbers::pi);
  if (wrapped <= -std::numbers::pi) wrapped += 2 * std::numbers::pi;
  return wrapped;
}

LockInDemodulator::LockInDemodulator(const LockInSettings& settings) : settings_(settings) {
  if (settings.width <= 0 || settings.height <= 0) throw std::invalid_argument("LockInDemodulator: empty frame size");
  if (!(settings.frequency_hz > 0)) throw std::invalid_argument("LockInDemodulator: frequency must be > 0");
  if (!(settings.measurement_periods >= 1) || settings.transient_periods < 0) {
    throw std::invalid_argument("LockInDemodulator: needs at least one measurement period");
  }
  omega_ = 2 * std::numbers::pi * settings.frequency_hz;
  const double period = 1 / settings.frequency_hz;
  window_start_s_ = settings.phase_reference_s + settings.transient_periods * period;
  window_end_s_ = window_start_s_ + settings.measurement_periods * period;
  window_mid_s_ = 0.5 * (window_start_s_ + window_end_s_);
  pixels_ = static_cast<std::size_t>(settings.width) * static_cast<std::size_t>(settings.height);
  padded_pixels_ = (pixels_ + kRunPixels - 1) / kRunPixels * kRunPixels;
  batch_design_.assign(3 * kBatchFrames, 0.0);
  sums_.assign(padded_pixels_ * 5, 0.0);
}

void LockInDemodulator::invalidate(const std::string& reason) {
  if (invalid_.empty()) invalid_ = reason;
}

void LockInDemodulator::frame_lost(std::uint64_t expected_id, std::uint64_t got_id) {
  ++stats_.gaps;
  invalidate("frame " + std::to_string(expected_id) + " was lost (the camera delivered " + std::to_string(got_id) +
             " next)");
}

void LockInDemodulator::add_frame(const std::uint16_t* pixels, std::size_t stride_px, std::uint64_t frame_id,
                                  double time_s) {
  add(pixels, stride_px, frame_id, time_s);
}

void LockInDemodulator::add_frame(const float* pixels, std::size_t stride_px, std::uint64_t frame_id, double time_s) {
  add(pixels, stride_px, frame_id, time_s);
}

template <class Pixel>
void LockInDemodulator::add(const Pixel* pixels, std::size_t stride_px, std::uint64_t frame_id, double time_s) {
  if (have_last_) {
    if (frame_id != last_id_ + 1) {
      ++stats_.gaps;
      std::ostringstream why;
      why << "frame ids jump from " << last_id_ << " to " << frame_id << ": " << (frame_id > last_id_ ? frame_id - last_id_ - 1 : 0)
          << " frame(s) missing";
      invalidate(why.str());
    }
    if (!(time_s > last_time_s_)) {
      invalidate("frame " + std::to_string(frame_id) + " is not later than the frame before it");
      return;
    }
  }
  have_last_ = true;
  last_id_ = frame_id;
  const double previous_time = last_time_s_;
  last_time_s_ = time_s;
  if (time_s < window_start_s_ || time_s >= window_end_s_) {
    ++stats_.frames_discarded;
    if (time_s >= window_end_s_) complete_ = true;
    return;
  }

  const int width = settings_.width;
  const int height = settings_.height;
  constexpr bool kMono16 = std::is_same_v<Pixel, std::uint16_t>;
  std::vector<Pixel>& batch = [this]() -> std::vector<Pixel>& {
    if constexpr (kMono16) {
      return batch_mono16_;
    } else {
      return batch_float_;
    }
  }();
  if (stats_.frames_used == 0) {
    if (!batch_mono16_.empty() || !batch_float_.empty()) {
      throw std::invalid_argument("LockInDemodulator: Mono16 and float frames cannot be mixed in one record");
    }
    batch.assign(padded_pixels_ * kBatchFrames, Pixel{});
    reference_.assign(padded_pixels_, 0.0f);
    for (int y = 0; y < height; ++y) {
      for (int x = 0; x < width; ++x) {
        reference_[static_cast<std::size_t>(y) * width + x] = static_cast<float>(pixels[y * stride_px + x]);
      }
    }
    first_used_s_ = time_s;
  } else {
    const double interval = time_s - previous_time;
    interval_sum_ += interval;
    interval_sum2_ += interval * interval;
    ++intervals_;
    stats_.max_interval_s = std::max(stats_.max_interval_s, interval);
  }
  last_used_s_ = time_s;
  ++stats_.frames_used;

  // tau in units of the half window keeps the normal matrix well conditioned.
  const double half_window = 0.5 * (window_end_s_ - window_start_s_);
  const double tau = (time_s - window_mid_s_) / half_window;
  const double theta = omega_ * (time_s - settings_.phase_reference_s);
  const double design[4] = {1.0, tau, std::cos(theta), std::sin(theta)};
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) normal_[i][j] += design[i] * design[j];
  }
  if (batch.size() != padded_pixels_ * kBatchFrames) {
    throw std::invalid_argument("LockInDemodulator: Mono16 and float frames cannot be mixed in one record");
  }
  // Run-major: pixel q of this frame goes to run q / kRunPixels, row batch_count_
  // of that run, so that the frame is written in long contiguous runs and a run's
  // frames lie close together for accumulate_batch.
  Pixel* slot = batch.data() + static_cast<std::size_t>(batch_count_) * kRunPixels;
  std::size_t q = 0;
  for (int y = 0; y < height; ++y) {
    const Pixel* row = pixels + y * stride_px;
    for (std::size_t x = 0; x < static_cast<std::size_t>(width);) {
      const std::size_t offset = q % kRunPixels;
      const std::size_t n = std::min(kRunPixels - offset, static_cast<std::size_t>(width) - x);
      std::copy_n(row + x, n, slot + q / kRunPixels * kBatchFrames * kRunPixels + offset);
      x += n;
      q += n;
    }
  }
  batch_design_[3 * batch_count_] = tau;
  batch_design_[3 * batch_count_ + 1] = design[2];
  batch_design_[3 * batch_count_ + 2] = design[3];
  if (++batch_count_ == kBatchFrames) flush_batch();
}

namespace {

// GCC compiles this once per instruction set below and picks the clone at load
// time; clang (the fuzz build) does not clone templates and gets the default code.
// Everything the clone runs is in its own body: a helper it calls would be
// compiled for the default target only (SSE2, partial sums spilled to the stack).
// Not under ThreadSanitizer: the clone's resolver runs while the dynamic linker
// relocates, before the TSan runtime is set up, and its instrumented entry
// crashed every TSan binary that links this file (gdb: accumulate_batch [clone
// .resolver] in _dl_relocate_object).
#if defined(__clang__) || defined(__SANITIZE_THREAD__)
#define THERMOCELL_SIMD_CLONES
#else
#define THERMOCELL_SIMD_CLONES __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#endif

// Folds `count` buffered frames into the per-pixel sums, one block of kBlock pixels
// at a time. A block's five partial sums stay in vector registers across the batch
// (5 x 32 floats: twenty of the 32 AVX-512VL registers), and its frames are read at
// a constant stride within one run of the batch (see add()); each double sum is
// read and written once per batch, not once per frame.
template <class Pixel>
THERMOCELL_SIMD_CLONES void accumulate_batch(const Pixel* batch, std::size_t blocks, int count,
                                             const float* reference, const float* tau, const float* cosine,
                                             const float* sine, double* sums) {
  constexpr std::size_t kBlock = LockInDemodulator::kBlockPixels;
  constexpr std::size_t kRun = LockInDemodulator::kRunPixels;
  constexpr std::size_t kBlocksPerRun = kRun / kBlock;
  const std::size_t plane = blocks * kBlock;
  for (std::size_t b = 0; b < blocks; ++b) {
    const std::size_t start = b * kBlock;
    const Pixel* block = batch + b / kBlocksPerRun * LockInDemodulator::kBatchFrames * kRun + b % kBlocksPerRun * kBlock;
    float s0[kBlock] = {}, s1[kBlock] = {}, s2[kBlock] = {}, s3[kBlock] = {}, s4[kBlock] = {};
    float ref[kBlock];
    for (std::size_t p = 0; p < kBlock; ++p) ref[p] = reference[start + p];
    for (int k = 0; k < count; ++k) {
      const Pixel* v = block + static_cast<std::size_t>(k) * kRun;
      const float t = tau[k], c = cosine[k], s = sine[k];
      for (std::size_t p = 0; p < kBlock; ++p) {
        const float value = static_cast<float>(v[p]) - ref[p];
        s0[p] += value;
        s1[p] += value * t;
        s2[p] += value * c;
        s3[p] += value * s;
        s4[p] += value * value;
      }
    }
    for (std::size_t p = 0; p < kBlock; ++p) {
      sums[start + p] += s0[p];
      sums[plane + start + p] += s1[p];
      sums[2 * plane + start + p] += s2[p];
      sums[3 * plane + start + p] += s3[p];
      sums[4 * plane + start + p] += s4[p];
    }
  }
}

}  // namespace

void LockInDemodulator::flush_batch() {
  if (batch_count_ == 0) return;
  float tau[kBatchFrames], cosine[kBatchFrames], sine[kBatchFrames];
  for (int k = 0; k < batch_count_; ++k) {
    tau[k] = static_cast<float>(batch_design_[3 * k]);
    cosine[k] = static_cast<float>(batch_design_[3 * k + 1]);
    sine[k] = static_cast<float>(batch_design_[3 * k + 2]);
  }
  const std::size_t blocks = padded_pixels_ / kBlockPixels;
  if (!batch_mono16_.empty()) {
    accumulate_batch(batch_mono16_.data(), blocks, batch_count_, reference_.data(), tau, cosine, sine, sums_.data());
  } else {
    accumulate_batch(batch_float_.data(), blocks, batch_count_, reference_.data(), tau, cosine, sine, sums_.data());
  }
  batch_count_ = 0;
}

LockInResult LockInDemodulator::finish() {
  flush_batch();
  LockInResult r;
  r.width = settings_.width;
  r.height = settings_.height;
  const double period = 1 / settings_.frequency_hz;
  stats_.frames_per_period = stats_.frames_used / settings_.measurement_periods;
  if (intervals_ > 0) {
    stats_.mean_interval_s = interval_sum_ / intervals_;
    stats_.interval_jitter_rms_s =
        std::sqrt(std::max(0.0, interval_sum2_ / intervals_ - stats_.mean_interval_s * stats_.mean_interval_s));
  }
  // The frames cover the window up to half an interval beyond the first and last one.
  const double half_interval = 0.5 * stats_.mean_interval_s;
  stats_.covered_periods = stats_.frames_used > 0
                               ? (std::min(last_used_s_ + half_interval, window_end_s_) -
                                  std::max(first_used_s_ - half_interval, window_start_s_)) /
                                     period
                               : 0.0;
  r.stats = stats_;
  r.invalid_reason = invalid_;
  if (stats_.frames_used < 5) {
    if (r.invalid_reason.empty()) {
      r.invalid_reason = "only " + std::to_string(stats_.frames_used) + " frames fell in the measurement window";
    }
    return r;
  }
  if (r.invalid_reason.empty() && stats_.frames_per_period < kMinFramesPerPeriod) {
    std::ostringstream why;
    why << stats_.frames_per_period << " frames per period, fewer than " << kMinFramesPerPeriod
        << ": the camera is too slow for " << settings_.frequency_hz << " Hz";
    r.invalid_reason = why.str();
  }
  // A frame missing without a frame-id gap shows as an interval of twice the mean;
  // 1.75 means leaves room for the jitter of software-timestamped frames (the
  // simulated camera's, up to half an interval on a loaded machine). The
  // demodulation itself uses each frame's own time, so jitter costs nothing.
  if (r.invalid_reason.empty() && stats_.max_interval_s > kMaxIntervalRatio * stats_.mean_interval_s + 1e-12) {
    std::ostringstream why;
    why << "a frame interval of " << stats_.max_interval_s << " s against a mean of " << stats_.mean_interval_s
        << " s: frames are missing";
    r.invalid_reason = why.str();
  }
  // The first and last frames fall within one interval of the window's edges.
  if (r.invalid_reason.empty() &&
      stats_.covered_periods < settings_.measurement_periods - stats_.mean_interval_s / period) {
    std::ostringstream why;
    why << "the record covers " << stats_.covered_periods << " of " << settings_.measurement_periods
        << " measurement periods";
    r.invalid_reason = why.str();
  }
  r.valid = r.invalid_reason.empty();

  Eigen::Matrix4d g;
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) g(i, j) = normal_[i][j];
  }
  const Eigen::Matrix4d g_inverse = g.inverse();
  const double half_window = 0.5 * (window_end_s_ - window_start_s_);
  const double n = stats_.frames_used;
  r.amplitude.resize(pixels_);
  r.phase.resize(pixels_);
  r.offset.resize(pixels_);
  r.drift.resize(pixels_);
  r.noise.resize(pixels_);
  r.snr.resize(pixels_);
  for (std::size_t p = 0; p < pixels_; ++p) {
    const std::size_t plane = padded_pixels_;
    const Eigen::Vector4d b(sums_[p], sums_[plane + p], sums_[2 * plane + p], sums_[3 * plane + p]);
    const Eigen::Vector4d beta = g_inverse * b;
    const double amplitude = std::hypot(beta(2), beta(3));
    const double rss = std::max(0.0, sums_[4 * plane + p] - beta.dot(b));
    const double noise = std::sqrt(rss / std::max(1.0, n - 4));
    r.amplitude[p] = static_cast<float>(amplitude);
    r.phase[p] = static_cast<float>(wrap_phase(std::atan2(beta(3), beta(2))));
    r.offset[p] = static_cast<float>(beta(0) + reference_[p]);
    r.drift[p] = static_cast<float>(beta(1) / half_window);
    r.noise[p] = static_cast<float>(noise);
    r.snr[p] = static_cast<float>(noise > 0 ? amplitude / (noise * std::sqrt(2.0 / n)) : INFINITY);
  }
  return r;
}

FourPointResult four_point(const std::vector<float>& s1, const std::vector<float>& s2, const std::vector<float>& s3,
                           const std::vector<float>& s4, bool quarter_period_averages) {
  // Averaging a sine over a quarter period around a sample point scales it by
  // sin(pi / 4) / (pi / 4) = 0.9003; undo that when the buckets are averages.
  const double gain = quarter_period_averages ? (std::numbers::pi / 4) / std::sin(std::numbers::pi / 4) : 1.0;
  FourPointResult r;
  r.amplitude.resize(s1.size());
  r.phase.resize(s1.size());
  for (std::size_t p = 0; p < s1.size(); ++p) {
    const double in_phase = s1[p] - s3[p];
    const double quadrature = s2[p] - s4[p];
    r.amplitude[p] = static_cast<float>(gain * 0.5 * std::hypot(in_phase, quadrature));
    r.phase[p] = static_cast<float>(wrap_phase(std::atan2(quadrature, in_phase)));
  }
  return r;
}

DftResult plain_dft(const std::vector<double>& samples, double frequency_hz, double frame_rate_hz,
                    double first_frame_phase_rad) {
  double re = 0, im = 0;
  const double step = 2 * std::numbers::pi * frequency_hz / frame_rate_hz;
  for (std::size_t k = 0; k < samples.size(); ++k) {
    const double theta = first_frame_phase_rad + step * static_cast<double>(k);
    re += samples[k] * std::cos(theta);
    im += samples[k] * std::sin(theta);
  }
  const double n = static_cast<double>(samples.size());
  return {2 * std::hypot(re, im) / n, wrap_phase(std::atan2(im, re))};
}

}  // namespace thermocell
