#include "reconstruction/lockin.hpp"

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
  batch_design_.assign(3 * kBatchFrames, 0.0);
  sums_.assign(pixels_ * 5, 0.0);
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
    batch.resize(pixels_ * kBatchFrames);
    reference_.resize(pixels_);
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
  if (batch.size() != pixels_ * kBatchFrames) {
    throw std::invalid_argument("LockInDemodulator: Mono16 and float frames cannot be mixed in one record");
  }
  Pixel* slot = batch.data() + static_cast<std::size_t>(batch_count_) * pixels_;
  for (int y = 0; y < height; ++y) {
    std::copy_n(pixels + y * stride_px, width, slot + static_cast<std::size_t>(y) * width);
  }
  batch_design_[3 * batch_count_] = tau;
  batch_design_[3 * batch_count_ + 1] = design[2];
  batch_design_[3 * batch_count_ + 2] = design[3];
  if (++batch_count_ == kBatchFrames) flush_batch();
}

namespace {

// Folds `count` buffered frames into the per-pixel sums. Pixels go in blocks of 64
// so that the five partial sums stay in registers / L1 across the batch; each
// accumulator is then read and written once per batch instead of once per frame.
template <class Pixel>
inline void accumulate_block(const Pixel* batch, std::size_t pixels, std::size_t start, int count,
                             const float* reference, const float* tau, const float* cosine, const float* sine,
                             double* sums) {
  constexpr std::size_t kBlock = 64;
  float s0[kBlock] = {}, s1[kBlock] = {}, s2[kBlock] = {}, s3[kBlock] = {}, s4[kBlock] = {};
  const float* ref = reference + start;
  for (int k = 0; k < count; ++k) {
    const Pixel* v = batch + static_cast<std::size_t>(k) * pixels + start;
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
  double* out = sums + 5 * start;
  for (std::size_t p = 0; p < kBlock; ++p) {
    out[5 * p] += s0[p];
    out[5 * p + 1] += s1[p];
    out[5 * p + 2] += s2[p];
    out[5 * p + 3] += s3[p];
    out[5 * p + 4] += s4[p];
  }
}

template <class Pixel>
void accumulate_tail(const Pixel* batch, std::size_t pixels, std::size_t start, int count, const float* reference,
                     const float* tau, const float* cosine, const float* sine, double* sums) {
  for (std::size_t p = start; p < pixels; ++p) {
    double* out = sums + 5 * p;
    for (int k = 0; k < count; ++k) {
      const float value = static_cast<float>(batch[static_cast<std::size_t>(k) * pixels + p]) - reference[p];
      out[0] += value;
      out[1] += value * tau[k];
      out[2] += value * cosine[k];
      out[3] += value * sine[k];
      out[4] += value * value;
    }
  }
}

// GCC clones this for AVX2 and picks the clone at load time; clang (the fuzz
// build) does not clone templates, and gets the default code.
#if defined(__clang__)
#define THERMOCELL_AVX2_CLONES
#else
#define THERMOCELL_AVX2_CLONES __attribute__((target_clones("avx2", "default")))
#endif

template <class Pixel>
THERMOCELL_AVX2_CLONES void accumulate_batch(const Pixel* batch, std::size_t pixels,
                                                                        int count, const float* reference,
                                                                        const float* tau, const float* cosine,
                                                                        const float* sine, double* sums) {
  constexpr std::size_t kBlock = 64;
  const std::size_t whole = pixels / kBlock * kBlock;
  for (std::size_t start = 0; start < whole; start += kBlock) {
    accumulate_block(batch, pixels, start, count, reference, tau, cosine, sine, sums);
  }
  accumulate_tail(batch, pixels, whole, count, reference, tau, cosine, sine, sums);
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
  if (!batch_mono16_.empty()) {
    accumulate_batch(batch_mono16_.data(), pixels_, batch_count_, reference_.data(), tau, cosine, sine, sums_.data());
  } else {
    accumulate_batch(batch_float_.data(), pixels_, batch_count_, reference_.data(), tau, cosine, sine, sums_.data());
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
    const double* s = sums_.data() + 5 * p;
    const Eigen::Vector4d b(s[0], s[1], s[2], s[3]);
    const Eigen::Vector4d beta = g_inverse * b;
    const double amplitude = std::hypot(beta(2), beta(3));
    const double rss = std::max(0.0, s[4] - beta.dot(b));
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
