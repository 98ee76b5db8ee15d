// tools/bench camera: frames per second delivered through Aravis from the thermal
// scene simulator (the demo panel, a field of the demo plan) at 640x512 Mono16,
// frames lost, render time per frame, and the frame latency from the camera's
// timestamp to the driver handing the frame to its sink.
#include <time.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <iostream>
#include <mutex>
#include <numbers>
#include <thread>
#include <vector>

#include "config/load.hpp"
#include "drivers/camera/aravis_camera.hpp"
#include "sim/scene/simulated_camera.hpp"
#include "sim/scene/thermal_scene.hpp"
#include "tests/support/event_loop.hpp"
#include "tools/benchmarks/bench_output.hpp"

namespace thermocell::bench {
namespace {

using namespace std::chrono_literals;

double realtime_s() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

struct LatencySink final : drivers::FrameSink {
  void on_frame(const drivers::FrameView& f) override {
    ++frames;
    // The simulated camera stamps frames with the real-time clock, in ns.
    const double latency = realtime_s() - static_cast<double>(f.device_timestamp_ns) * 1e-9;
    const std::lock_guard lock(mutex);
    latencies_ms.push_back(latency * 1000);
  }
  void on_frame_lost(std::uint64_t, std::uint64_t) override { ++lost; }
  std::atomic<std::uint64_t> frames{0};
  std::atomic<std::uint64_t> lost{0};
  std::mutex mutex;
  std::vector<double> latencies_ms;
};

}  // namespace

int run_camera_bench(int trials, const std::string& source_dir) {
  const SteadyClock clock;
  const config::CellConfig cell = config::load_cell(source_dir + "/config/cells/demo.yaml");
  const config::PlanConfig& plan = cell.plans.at(0).plan;
  sim::SceneSources sources;
  sources.lamp_power_pct = [](Clock::time_point t) { return 50 + 40 * std::cos(2 * std::numbers::pi * 0.4 * to_seconds(t)); };
  sim::ThermalScene scene(*cell.scene, cell.calibration.flange_from_cam, sources, clock);
  scene.set_fixed_camera(plan.fields.at(plan.fields.size() / 2).base_from_cam.inverse());
  scene.set_excitation_frequency(0.4);
  sim::SimulatedGigECamera device(scene, clock);
  device.start();

  const double seconds = std::clamp(trials / 100.0, 2.0, 20.0);
  for (const int packet : {0, 8000}) {
    for (const double rate : {200.0, 300.0, 400.0}) {
      test::EventLoop loop;
      config::CameraConfig c = cell.camera;
      c.device = "127.0.0.1";
      c.packet_size_bytes = packet;
      c.buffer_count = 64;
      drivers::AravisCamera camera(loop.io(), c, scene.width(), scene.height(), clock);
      const auto ok = [](const drivers::Result<>& r, const char* what) {
        if (!r.ok()) std::cerr << "thermocell-bench camera: " << what << ": " << r.error().to_string() << "\n";
        return r.ok();
      };
      if (!ok(loop.call<drivers::Done>([&](auto done) { camera.configure(clock.now() + 5s, done); }), "configure") ||
          !ok(loop.call<drivers::Done>([&](auto done) { camera.activate(clock.now() + 5s, done); }), "activate")) {
        return 1;
      }
      LatencySink sink;
      const std::uint64_t rendered_before = device.frames_rendered();
      if (!ok(loop.call<drivers::Done>([&](auto done) { camera.start_stream({rate}, sink, clock.now() + 5s, done); }),
              "stream")) {
        return 1;
      }
      const auto started = std::chrono::steady_clock::now();
      std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
      const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
      const std::uint64_t frames = sink.frames.load();
      const auto stats = loop.call<drivers::StreamStats>([&](auto done) { camera.stop_stream(clock.now() + 5s, done); });
      loop.stop();
      const std::string name = "640x512 Mono16 at " + std::to_string(static_cast<int>(rate)) + " Hz, packet " +
                               std::to_string(camera.statistics().packet_size) + " B";
      emit("camera", name, "frames_per_s", static_cast<double>(frames) / elapsed, "1/s");
      emit("camera", name, "ratio_delivered_to_requested", static_cast<double>(frames) / elapsed / rate, "ratio");
      emit("camera", name, "frames_lost", stats.ok() ? static_cast<double>(stats.value().lost + stats.value().incomplete) : NAN,
           "frames");
      emit("camera", name, "frames_rendered", static_cast<double>(device.frames_rendered() - rendered_before), "frames");
      std::vector<double> latencies;
      {
        const std::lock_guard lock(sink.mutex);
        latencies = sink.latencies_ms;
      }
      emit("camera", name, "latency_p50_ms", percentile(latencies, 50), "ms");
      emit("camera", name, "latency_p99_ms", percentile(latencies, 99), "ms");
    }
  }
  const auto s = scene.statistics();
  emit("camera", "scene render", "frame_ms_last", s.last_frame_ms, "ms");
  emit("camera", "scene render", "field_build_ms", s.last_build_ms, "ms");
  // Render time alone, without the network: the bound of a dry run's frame rate.
  std::vector<std::uint16_t> frame(static_cast<std::size_t>(scene.width()) * scene.height());
  const int renders = 200;
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < renders; ++i) {
    scene.render(clock.now(), frame.data(), scene.width(), scene.height(), static_cast<std::size_t>(scene.width()));
  }
  const double per_frame_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / renders;
  emit("camera", "scene render", "render_ms_mean", per_frame_ms, "ms");
  emit("camera", "scene render", "render_frames_per_s", 1000 / per_frame_ms, "1/s");
  device.stop();
  return 0;
}

}  // namespace thermocell::bench
