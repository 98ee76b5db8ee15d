#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <vector>

#include "reconstruction/lockin/lockin.hpp"

// Synthetic lock-in records with known amplitude and phase, for the lock-in tests
// and tools/bench lockin.
namespace thermocell::test {

struct RecordSpec {
  int width = 64, height = 32;
  double frequency_hz = 0.1;
  double phase_reference_s = 3.0;
  int transient_periods = 1;
  double measurement_periods = 5;
  double frame_rate_hz = 25;      // nominal
  double clock_rate_error = 0;    // the camera runs (1 + e) times slower than nominal
  double jitter_fraction = 0;     // uniform +- fraction of the nominal interval
  double offset = 1000;           // counts
  double drift_per_record = 0;    // counts over the measurement window
  double amplitude = 20;          // counts, every pixel
  double phase_rad = 0.7;         // every pixel
  double noise = 0;               // counts, Gaussian
  bool quantize = false;          // round to Mono16 counts
  double extra_periods = 0.3;     // frames after the window, so it is complete
};

struct RecordFrame {
  std::vector<std::uint16_t> mono16;
  std::vector<float> value;
  std::uint64_t id = 0;
  double time_s = 0;
};

// Calls `sink(frame)` for each frame from the phase reference on.
template <class Sink>
void generate_record(const RecordSpec& spec, std::mt19937_64& rng, Sink&& sink) {
  std::normal_distribution<double> noise(0, spec.noise > 0 ? spec.noise : 1e-300);
  std::uniform_real_distribution<double> jitter(-spec.jitter_fraction, spec.jitter_fraction);
  const double period = 1 / spec.frequency_hz;
  const double window_start = spec.phase_reference_s + spec.transient_periods * period;
  const double window_mid = window_start + 0.5 * spec.measurement_periods * period;
  const double window = spec.measurement_periods * period;
  const double end = window_start + (spec.measurement_periods + spec.extra_periods) * period;
  const double interval = (1 + spec.clock_rate_error) / spec.frame_rate_hz;
  RecordFrame frame;
  frame.mono16.resize(static_cast<std::size_t>(spec.width) * spec.height);
  frame.value.resize(frame.mono16.size());
  for (std::uint64_t k = 0;; ++k) {
    const double t = spec.phase_reference_s + 0.37 * interval + static_cast<double>(k) * interval + jitter(rng) * interval;
    if (t >= end) break;
    const double clean = spec.offset + spec.drift_per_record * (t - window_mid) / window +
                         spec.amplitude * std::cos(2 * std::numbers::pi * spec.frequency_hz * (t - spec.phase_reference_s) -
                                                   spec.phase_rad);
    for (std::size_t p = 0; p < frame.value.size(); ++p) {
      double v = clean + (spec.noise > 0 ? noise(rng) : 0.0);
      if (spec.quantize) v = std::round(v);
      frame.value[p] = static_cast<float>(v);
      frame.mono16[p] = static_cast<std::uint16_t>(std::clamp(std::lround(v), 0L, 65535L));
    }
    frame.id = k + 1;
    frame.time_s = t;
    sink(frame);
  }
}

inline LockInSettings settings_for(const RecordSpec& spec) {
  LockInSettings s;
  s.width = spec.width;
  s.height = spec.height;
  s.frequency_hz = spec.frequency_hz;
  s.phase_reference_s = spec.phase_reference_s;
  s.transient_periods = spec.transient_periods;
  s.measurement_periods = spec.measurement_periods;
  return s;
}

}  // namespace thermocell::test
