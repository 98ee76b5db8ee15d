#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>

#include "reconstruction/lockin/lockin.hpp"
#include "tests/support/lockin_record.hpp"

using namespace thermocell;

namespace {

// Demodulates the record, handing each frame to `feed` (which may drop, renumber
// or report frames) instead of straight to the demodulator.
template <class Feed>
LockInResult demodulate_with(const test::RecordSpec& spec, Feed&& feed) {
  std::mt19937_64 rng(1);
  LockInDemodulator d(test::settings_for(spec));
  test::generate_record(spec, rng, [&](const test::RecordFrame& f) { feed(d, f); });
  return d.finish();
}

LockInResult demodulate(const test::RecordSpec& spec, std::uint64_t seed = 1, bool use_float = true) {
  std::mt19937_64 rng(seed);
  LockInDemodulator d(test::settings_for(spec));
  test::generate_record(spec, rng, [&](const test::RecordFrame& f) {
    if (use_float) {
      d.add_frame(f.value.data(), spec.width, f.id, f.time_s);
    } else {
      d.add_frame(f.mono16.data(), spec.width, f.id, f.time_s);
    }
  });
  return d.finish();
}

double mean(const std::vector<float>& v) {
  double s = 0;
  for (float x : v) s += x;
  return s / static_cast<double>(v.size());
}

double spread(const std::vector<float>& v) {
  const double m = mean(v);
  double s = 0;
  for (float x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size() - 1));
}

}  // namespace

TEST_CASE("Lock-in recovers amplitude and phase exactly from a clean record", "[lockin]") {
  test::RecordSpec spec;
  const LockInResult r = demodulate(spec);
  REQUIRE(r.valid);
  CHECK(r.stats.frames_used == 1250);  // 5 periods of 10 s at 25 Hz
  CHECK(mean(r.amplitude) == Approx(20).epsilon(1e-5));
  CHECK(mean(r.phase) == Approx(0.7).margin(1e-5));
  CHECK(mean(r.offset) == Approx(1000).epsilon(1e-6));
  // The batch sums are float: the residual of a clean record is 1e-4 of the amplitude.
  CHECK(mean(r.noise) < 0.01);
}

TEST_CASE("Drift, a non-integer record, jitter and a clock-rate error do not bias the estimate", "[lockin]") {
  test::RecordSpec spec;
  spec.measurement_periods = 10;
  spec.drift_per_record = 40;      // twice the amplitude: the surface warms up
  spec.jitter_fraction = 0.01;
  spec.clock_rate_error = 0.001;
  spec.frame_rate_hz = 23.7;       // 237 frames per 10 periods: no integer relation
  spec.phase_rad = -2.9;
  const LockInResult r = demodulate(spec);
  REQUIRE(r.valid);
  CHECK(mean(r.amplitude) == Approx(20).epsilon(1e-5));
  CHECK(mean(r.phase) == Approx(-2.9).margin(1e-5));
  // drift: 40 counts over 100 s
  CHECK(mean(r.drift) == Approx(0.4).epsilon(1e-4));
  CHECK(r.stats.interval_jitter_rms_s > 0);
  CHECK(r.stats.interval_jitter_rms_s < 0.01 / 23.7);
}

TEST_CASE("Phase is the lag behind the lamps, wrapped to -pi < phase <= pi", "[lockin]") {
  for (double phase : {-3.0, -1.0, 0.0, 1.5, 3.1, std::numbers::pi}) {
    test::RecordSpec spec;
    spec.width = spec.height = 4;
    spec.phase_rad = phase;
    const LockInResult r = demodulate(spec);
    REQUIRE(r.valid);
    const double expected = wrap_phase(phase);
    // pi and -pi are the same lag; our convention reports +pi.
    CHECK(std::abs(wrap_phase(r.phase[0] - expected)) < 1e-5);
    CHECK(r.phase[0] > -std::numbers::pi);
    CHECK(r.phase[0] <= std::numbers::pi);
  }
  CHECK(wrap_phase(-std::numbers::pi) == std::numbers::pi);
  CHECK(wrap_phase(3 * std::numbers::pi / 2) == Approx(-std::numbers::pi / 2));
}

TEST_CASE("Noise: the spread over pixels matches sigma sqrt(2/N), and the noise image sees sigma", "[lockin]") {
  test::RecordSpec spec;
  spec.width = 64;
  spec.height = 64;  // 4096 independent pixels
  spec.noise = 2.0;
  spec.measurement_periods = 8;
  const LockInResult r = demodulate(spec, 7);
  REQUIRE(r.valid);
  const double n = r.stats.frames_used;
  const double sigma_a = 2.0 * std::sqrt(2 / n);
  const double sigma_phi = sigma_a / 20.0;
  // 4096 samples estimate a standard deviation to about 1.1 %; allow 5 %.
  CHECK(spread(r.amplitude) == Approx(sigma_a).epsilon(0.05));
  CHECK(spread(r.phase) == Approx(sigma_phi).epsilon(0.05));
  CHECK(mean(r.amplitude) == Approx(20).margin(3 * sigma_a / 64));
  CHECK(mean(r.noise) == Approx(2.0).epsilon(0.01));
  CHECK(mean(r.snr) == Approx(20 / sigma_a).epsilon(0.05));
}

TEST_CASE("Mono16 input gives the float result within quantisation", "[lockin]") {
  test::RecordSpec spec;
  spec.quantize = true;
  spec.noise = 0.5;
  const LockInResult from_float = demodulate(spec, 3, true);
  const LockInResult from_mono16 = demodulate(spec, 3, false);
  REQUIRE(from_mono16.valid);
  for (std::size_t p = 0; p < from_float.amplitude.size(); p += 97) {
    CHECK(from_mono16.amplitude[p] == Approx(from_float.amplitude[p]).margin(1e-3));
  }
}

TEST_CASE("A dropped frame, a too slow camera or a short record make the result invalid", "[lockin]") {
  SECTION("frame-id gap") {
    test::RecordSpec spec;
    spec.width = spec.height = 4;
    const LockInResult r = demodulate_with(spec, [&](LockInDemodulator& d, const test::RecordFrame& f) {
      if (f.id != 120) d.add_frame(f.value.data(), spec.width, f.id, f.time_s);
    });
    CHECK_FALSE(r.valid);
    CHECK(r.invalid_reason == "frame ids jump from 119 to 121: 1 frame(s) missing");
    CHECK(r.stats.gaps == 1);
  }
  SECTION("the camera reports a lost frame") {
    test::RecordSpec spec;
    spec.width = spec.height = 4;
    const LockInResult r = demodulate_with(spec, [&](LockInDemodulator& d, const test::RecordFrame& f) {
      d.add_frame(f.value.data(), spec.width, f.id, f.time_s);
      if (f.id == 50) d.frame_lost(51, 52);
    });
    CHECK_FALSE(r.valid);
    CHECK(r.invalid_reason == "frame 51 was lost (the camera delivered 52 next)");
  }
  SECTION("fewer than 10 frames per period") {
    test::RecordSpec spec;
    spec.width = spec.height = 4;
    spec.frame_rate_hz = 0.8;  // 8 frames per 10 s period
    const LockInResult r = demodulate(spec);
    CHECK_FALSE(r.valid);
    CHECK_THAT(r.invalid_reason, Catch::StartsWith("8 frames per period, fewer than 10"));
  }
  SECTION("the record stops early") {
    test::RecordSpec spec;
    spec.width = spec.height = 4;
    spec.extra_periods = -1.5;  // the stream ends 1.5 periods before the window does
    const LockInResult r = demodulate(spec);
    CHECK_FALSE(r.valid);
    CHECK_THAT(r.invalid_reason, Catch::StartsWith("the record covers 3.") && Catch::EndsWith("of 5 measurement periods"));
  }
  SECTION("a silent gap in the timestamps") {
    test::RecordSpec spec;
    spec.width = spec.height = 4;
    std::uint64_t id = 0;
    const LockInResult r = demodulate_with(spec, [&](LockInDemodulator& d, const test::RecordFrame& f) {
      if (f.id >= 600 && f.id < 603) return;  // three frames vanish, ids renumbered
      d.add_frame(f.value.data(), spec.width, ++id, f.time_s);
    });
    CHECK_FALSE(r.valid);
    CHECK_THAT(r.invalid_reason, Catch::Contains("frames are missing"));
  }
}

TEST_CASE("Four-point method on a hand-computed case", "[lockin]") {
  // offset 100, A = 10, phi = 30 deg: S1 = 100 + 10 cos 30, S2 = 100 + 10 sin 30,
  // S3 = 100 - 10 cos 30, S4 = 100 - 10 sin 30.
  const float c = static_cast<float>(10 * std::cos(std::numbers::pi / 6));
  const FourPointResult r = four_point({100 + c}, {105}, {100 - c}, {95}, false);
  CHECK(r.amplitude[0] == Approx(10).epsilon(1e-6));
  CHECK(r.phase[0] == Approx(std::numbers::pi / 6).epsilon(1e-6));
  // Quarter-period averages of the same sine are 0.9003 of it; the method undoes that.
  const float k = static_cast<float>(std::sin(std::numbers::pi / 4) / (std::numbers::pi / 4));
  const FourPointResult averaged = four_point({100 + k * c}, {100 + k * 5}, {100 - k * c}, {100 - k * 5}, true);
  CHECK(averaged.amplitude[0] == Approx(10).epsilon(1e-5));
}

TEST_CASE("A plain DFT is biased by offset leakage on a non-integer record, the demodulator is not", "[lockin]") {
  test::RecordSpec spec;
  spec.width = spec.height = 2;
  spec.measurement_periods = 10;
  spec.extra_periods = 0.25;  // the DFT takes all 10.25 periods
  spec.transient_periods = 0;
  spec.frame_rate_hz = 20;
  std::vector<double> samples;
  double first_phase = NAN;
  std::mt19937_64 rng(1);
  LockInDemodulator d(test::settings_for(spec));
  test::generate_record(spec, rng, [&](const test::RecordFrame& f) {
    d.add_frame(f.value.data(), spec.width, f.id, f.time_s);
    if (std::isnan(first_phase)) first_phase = 2 * std::numbers::pi * spec.frequency_hz * (f.time_s - spec.phase_reference_s);
    samples.push_back(f.value[0]);
  });
  const DftResult dft = plain_dft(samples, spec.frequency_hz, spec.frame_rate_hz, first_phase);
  const LockInResult r = d.finish();
  CHECK(std::abs(dft.amplitude - 20) / 20 > 0.1);  // tens of percent
  CHECK(r.amplitude[0] == Approx(20).epsilon(1e-5));
}

TEST_CASE("Each pixel keeps its own signal across batch runs, row padding and a partial last batch", "[lockin]") {
  // 37 x 29 pixels: rows of no whole block, more pixels than one run of the batch,
  // rows padded to a stride of 41; 7.3 periods of 29 frames, so the record ends in a
  // partial batch. Every pixel has its own amplitude, phase and offset, so a pixel
  // folded into its neighbour's sums shows.
  const int width = 37, height = 29;
  const std::size_t stride = 41;
  static_assert(width * height > static_cast<int>(LockInDemodulator::kRunPixels));
  const LockInSettings s{.width = width, .height = height, .frequency_hz = 0.5, .phase_reference_s = 1.0,
                         .transient_periods = 0, .measurement_periods = 7.3};
  const auto amplitude = [](int x, int y) { return 5.0 + 0.5 * x + 0.25 * y; };
  const auto phase = [](int x, int y) { return 0.05 * x - 0.07 * y; };
  const auto offset = [](int x, int y) { return 900.0 + 3 * x + 11 * y; };
  for (const bool mono16 : {false, true}) {
    LockInDemodulator d(s);
    std::vector<float> value(stride * height, -1.0f);
    std::vector<std::uint16_t> counts(stride * height, 0xffff);
    const double interval = 1 / (29 * s.frequency_hz);
    std::uint64_t id = 0;
    for (double t = s.phase_reference_s + 0.5 * interval; !d.window_complete(); t += interval) {
      const double theta = 2 * std::numbers::pi * s.frequency_hz * (t - s.phase_reference_s);
      for (int y = 0; y < height; ++y) {
        for (int x = 0; x < width; ++x) {
          const double v = offset(x, y) + amplitude(x, y) * std::cos(theta - phase(x, y));
          value[y * stride + static_cast<std::size_t>(x)] = static_cast<float>(v);
          counts[y * stride + static_cast<std::size_t>(x)] = static_cast<std::uint16_t>(std::lround(v * 16));
        }
      }
      if (mono16) {
        d.add_frame(counts.data(), stride, ++id, t);
      } else {
        d.add_frame(value.data(), stride, ++id, t);
      }
    }
    const LockInResult r = d.finish();
    INFO((mono16 ? "Mono16, 16 counts a unit" : "float"));
    REQUIRE(r.valid);
    REQUIRE(r.stats.frames_used % LockInDemodulator::kBatchFrames != 0);
    // Mono16 rounds each sample to 1/16 of a unit: sigma 0.018, 0.003 on the fit.
    const double scale = mono16 ? 16 : 1, tolerance = mono16 ? 0.02 : 2e-3;
    int wrong = 0;
    for (int y = 0; y < height; ++y) {
      for (int x = 0; x < width; ++x) {
        const std::size_t p = static_cast<std::size_t>(y) * width + x;
        const bool ok = std::abs(r.amplitude[p] / scale - amplitude(x, y)) < tolerance &&
                        std::abs(wrap_phase(r.phase[p] - phase(x, y))) < tolerance / 4 &&
                        std::abs(r.offset[p] / scale - offset(x, y)) < tolerance;
        if (!ok && wrong++ < 3) {
          UNSCOPED_INFO("pixel (" << x << ", " << y << "): A " << r.amplitude[p] / scale << " want " << amplitude(x, y)
                                  << ", phi " << r.phase[p] << " want " << phase(x, y) << ", offset "
                                  << r.offset[p] / scale << " want " << offset(x, y));
        }
      }
    }
    CHECK(wrong == 0);
  }
}
