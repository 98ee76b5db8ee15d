// tools/bench lockin: throughput of the streaming demodulator on one core, and its
// accuracy against the noise limit sigma_A = sigma sqrt(2/N), sigma_phi = sigma_A / A.
#include <chrono>
#include <cmath>
#include <cstring>
#include <numbers>
#include <random>

#include "reconstruction/lockin/lockin.hpp"
#include "tests/support/lockin_record.hpp"
#include "tools/benchmarks/bench_output.hpp"

namespace thermocell::bench {
namespace {

// One core's memory bandwidth, read and write counted: the best of five copies of
// 256 MB, a buffer far larger than any cache.
double memory_bandwidth_gb_per_s() {
  const std::size_t bytes = std::size_t{256} << 20;
  std::vector<char> from(bytes, 1), to(bytes, 0);
  double best = 0;
  for (int trial = 0; trial < 5; ++trial) {
    const auto start = std::chrono::steady_clock::now();
    std::memcpy(to.data(), from.data(), bytes);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    best = std::max(best, 2.0 * static_cast<double>(bytes) / seconds / 1e9);
    from[static_cast<std::size_t>(trial)] = to[bytes - 1];  // the copy is used
  }
  return best;
}

void throughput(int width, int height, int frames, double bandwidth_gb_per_s) {
  // 32 distinct frames of noise around an offset, cycled with increasing ids and times.
  std::mt19937_64 rng(1);
  std::normal_distribution<double> noise(8000, 30);
  const std::size_t pixels = static_cast<std::size_t>(width) * height;
  std::vector<std::vector<std::uint16_t>> pool(32, std::vector<std::uint16_t>(pixels));
  for (auto& frame : pool) {
    for (auto& p : frame) p = static_cast<std::uint16_t>(noise(rng));
  }
  LockInSettings s;
  s.width = width;
  s.height = height;
  s.frequency_hz = 1.0;
  s.phase_reference_s = 0;
  s.transient_periods = 0;
  s.measurement_periods = frames / 100.0 + 1;  // 100 frames per period, window never closes
  LockInDemodulator d(s);
  const auto start = std::chrono::steady_clock::now();
  for (int k = 0; k < frames; ++k) d.add_frame(pool[k % pool.size()].data(), width, k + 1, 0.005 + k * 0.01);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const auto finish_start = std::chrono::steady_clock::now();
  const LockInResult r = d.finish();
  const double finish_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - finish_start).count();
  const std::string c = std::to_string(width) + "x" + std::to_string(height) + " mono16";
  const double fps = frames / seconds;
  emit("lockin", c, "frames_per_s", fps, "frames/s");
  // DRAM traffic per pixel and frame: the camera's 2 B read, the batch copy
  // written (2 B, plus the 2 B the write-allocate reads) and read back (2 B), and
  // the five double sums read and written once per batch.
  const double bytes_per_pixel = 2 + 2 + 2 + 2 + 5 * 8 * 2.0 / LockInDemodulator::kBatchFrames;
  const double traffic = fps * static_cast<double>(pixels) * bytes_per_pixel / 1e9;
  emit("lockin", c, "memory_traffic_gb_per_s", traffic, "GB/s");
  emit("lockin", c, "fraction_of_memory_bandwidth", traffic / bandwidth_gb_per_s, "ratio");
  emit("lockin", c, "frames_per_s_at_memory_bandwidth", bandwidth_gb_per_s * 1e9 / (static_cast<double>(pixels) * bytes_per_pixel),
       "frames/s");
  emit("lockin", c, "finish_ms", finish_s * 1e3, "ms");
  emit("lockin", c, "ratio_frames_per_s_vs_target_8000", fps / 8000, "ratio");
  if (r.stats.frames_used != frames) emit("lockin", c, "error_frames_lost", frames - r.stats.frames_used, "frames");
}

void accuracy() {
  // A cell's case: offset 1000 counts, drift 2 counts over the record, 10.25
  // periods, 1 % jitter, 0.1 % camera clock-rate error; 20 frames per period,
  // noise 2 counts (NETD 20 mK at 100 counts/K), amplitude 10 counts.
  test::RecordSpec spec;
  spec.width = 64;
  spec.height = 64;
  spec.frequency_hz = 0.1;
  spec.frame_rate_hz = 2.0;
  spec.transient_periods = 1;
  spec.measurement_periods = 10.25;
  spec.jitter_fraction = 0.01;
  spec.clock_rate_error = 0.001;
  spec.offset = 1000;
  spec.drift_per_record = 2;
  spec.amplitude = 10;
  spec.phase_rad = 0.8;
  spec.noise = 2;
  spec.extra_periods = 0.2;
  const int records = 8;
  std::vector<double> amplitude, phase, dft_amplitude, dft_phase;
  double frames = 0;
  for (int rec = 0; rec < records; ++rec) {
    std::mt19937_64 rng(100 + rec);
    LockInDemodulator d(test::settings_for(spec));
    const std::size_t pixels = static_cast<std::size_t>(spec.width) * spec.height;
    // The plain DFT: all measurement-window frames taken as uniformly spaced at
    // the nominal rate, phase from the first frame, no offset or drift model.
    std::vector<std::vector<double>> series(pixels);
    double first_phase = NAN;
    test::generate_record(spec, rng, [&](const test::RecordFrame& f) {
      d.add_frame(f.mono16.data(), spec.width, f.id, f.time_s);
      if (f.time_s >= d.window_start_s() && f.time_s < d.window_end_s()) {
        if (std::isnan(first_phase)) {
          first_phase = 2 * std::numbers::pi * spec.frequency_hz * (f.time_s - spec.phase_reference_s);
        }
        for (std::size_t p = 0; p < pixels; ++p) series[p].push_back(f.mono16[p]);
      }
    });
    const LockInResult r = d.finish();
    if (!r.valid) {
      emit("lockin", "accuracy", "error_invalid_record", 1, r.invalid_reason);
      return;
    }
    frames = r.stats.frames_used;
    for (std::size_t p = 0; p < pixels; ++p) {
      amplitude.push_back(r.amplitude[p]);
      phase.push_back(r.phase[p]);
      const DftResult dft = plain_dft(series[p], spec.frequency_hz, spec.frame_rate_hz, first_phase);
      dft_amplitude.push_back(dft.amplitude);
      dft_phase.push_back(dft.phase);
    }
  }
  const auto stddev = [](const std::vector<double>& v) {
    const double m = mean(v);
    double s = 0;
    for (double x : v) s += (x - m) * (x - m);
    return std::sqrt(s / static_cast<double>(v.size() - 1));
  };
  const double limit_a = spec.noise * std::sqrt(2 / frames);
  const double limit_phi = limit_a / spec.amplitude;
  const std::string c = "offset 1000, drift 2, 10.25 periods, jitter 1 %, clock +0.1 %, sigma 2, A 10";
  emit("lockin", c, "frames_per_record", frames, "frames");
  emit("lockin", c, "amplitude_spread", stddev(amplitude), "counts");
  emit("lockin", c, "ratio_amplitude_spread_vs_limit", stddev(amplitude) / limit_a, "ratio");
  emit("lockin", c, "ratio_phase_spread_vs_limit", stddev(phase) / limit_phi, "ratio");
  const double bias_a = 100 * (mean(amplitude) - spec.amplitude) / spec.amplitude;
  const double bias_phi = (mean(phase) - spec.phase_rad) * 180 / std::numbers::pi;
  emit("lockin", c, "amplitude_bias_pct", bias_a, "%");
  emit("lockin", c, "amplitude_bias_standard_error_pct", 100 * stddev(amplitude) / std::sqrt(static_cast<double>(amplitude.size())) / spec.amplitude, "%");
  emit("lockin", c, "phase_bias_deg", bias_phi, "deg");
  emit("lockin", c, "phase_bias_standard_error_deg", stddev(phase) / std::sqrt(static_cast<double>(phase.size())) * 180 / std::numbers::pi, "deg");
  const double dft_bias_a = 100 * (mean(dft_amplitude) - spec.amplitude) / spec.amplitude;
  const double dft_bias_phi = (mean(dft_phase) - spec.phase_rad) * 180 / std::numbers::pi;
  emit("lockin", c + ", plain DFT", "amplitude_bias_pct", dft_bias_a, "%");
  emit("lockin", c + ", plain DFT", "phase_bias_deg", dft_bias_phi, "deg");
  emit("lockin", c, "ratio_amplitude_abs_bias_dft_vs_ours", std::abs(dft_bias_a) / std::max(std::abs(bias_a), 1e-9), "ratio");
}

}  // namespace

int run_lockin_bench(int /*trials*/) {
  const double bandwidth = memory_bandwidth_gb_per_s();
  emit("lockin", "memcpy of 256 MB, one core", "memory_bandwidth_gb_per_s", bandwidth, "GB/s");
  throughput(640, 512, 6000, bandwidth);
  throughput(1024, 768, 3000, bandwidth);
  accuracy();
  return 0;
}

}  // namespace thermocell::bench
