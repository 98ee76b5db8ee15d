// The camera driver against the thermal scene served as a GigE Vision camera on
// loopback (Aravis' fake GigE camera): the same Aravis code path as a real camera.
#include <catch2/catch.hpp>

#include <future>

#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <numbers>
#include <thread>
#include <vector>

#include "drivers/camera/aravis_camera.hpp"
#include "sim/scene/simulated_camera.hpp"
#include "sim/scene/thermal_scene.hpp"
#include "tests/support/event_loop.hpp"
#include "tests/support/eventually.hpp"
#include "tests/support/field_render.hpp"
#include "tests/support/plate_scene.hpp"

using namespace std::chrono_literals;
using namespace thermocell;
using drivers::Done;

using test::eventually;

namespace {

// Declared before the camera in each test: the camera's thread writes into it until
// the stream stops, also when a failed REQUIRE ends the test first.
struct CollectingSink final : drivers::FrameSink {
  void on_frame(const drivers::FrameView& f) override {
    const std::lock_guard lock(mutex);
    ids.push_back(f.frame_id);
    times.push_back(to_seconds(f.host_time));
    if (f.device_timestamp_ns == 0) ++unstamped;  // Catch2 asserts only on the test's thread
    centre.push_back(f.pixels[static_cast<std::size_t>(f.height / 2) * f.stride_px + f.width / 2]);
    width = f.width;
    narrowest = narrowest == 0 ? f.width : std::min(narrowest, f.width);
  }
  void on_frame_lost(std::uint64_t, std::uint64_t) override { ++lost; }
  std::size_t frames() {
    const std::lock_guard lock(mutex);
    return ids.size();
  }
  std::mutex mutex;
  std::vector<std::uint64_t> ids;
  std::vector<double> times;
  std::vector<std::uint16_t> centre;
  int width = 0;
  int narrowest = 0;
  std::atomic<int> lost{0};
  std::atomic<int> unstamped{0};
};

// Under ThreadSanitizer every memory access of the scene's renderer and every
// call the stream thread makes is checked, and the simulated camera cannot keep up
// with a 100 fps stream of 1400-byte packets: no frame was complete within the
// 600 ms that fail the stream. There the tests stream ten times slower, with ten
// times the frame timeout: they look for races, the release suite for throughput.
// AddressSanitizer keeps up alone, but not beside another test on CI's two cores
// (no frame within 600 ms, seen in CI and again here with both cores busy): four
// times slower there.
#if defined(__SANITIZE_THREAD__)
constexpr int kSlowdown = 10;
#elif defined(__SANITIZE_ADDRESS__)
constexpr int kSlowdown = 4;
#else
constexpr int kSlowdown = 1;
#endif
constexpr double stream_hz(double hz) { return hz / kSlowdown; }
constexpr std::chrono::milliseconds scaled(std::chrono::milliseconds wait) { return wait * kSlowdown; }

config::CameraConfig camera_config() {
  config::CameraConfig c;
  c.device = "127.0.0.1";
  c.buffer_count = 32;
  c.frame_timeout_ms = 200 * kSlowdown;
  c.features = {{"IRFormat", "TemperatureLinear10mK"}};
  return c;
}

// The scene, its GigE Vision camera, and the driver on its event loop.
struct CameraCell {
  explicit CameraCell(config::CameraConfig config = camera_config())
      : scene(test::plate_scene(), Rigid3d(), lamps(), clock), device(scene, clock) {
    scene.set_fixed_camera(test::camera_above(Eigen::Vector3d::Zero(), 550));
    scene.set_excitation_frequency(0.1);
    device.start();
    camera.emplace(loop.io(), config, scene.width(), scene.height(), clock);
    camera->set_fault_handler([this](const Fault& e) {
      faults.fetch_add(1);
      fault_status = static_cast<int>(e.status);
    });
  }
  ~CameraCell() {
    loop.stop();
    camera.reset();
    device.stop();
  }
  static sim::SceneSources lamps() {
    sim::SceneSources s;
    s.lamp_power_pct = [](Clock::time_point t) { return 50 + 40 * std::cos(2 * std::numbers::pi * 0.1 * to_seconds(t)); };
    return s;
  }
  drivers::Result<Done> configure() { return loop.call<Done>([&](auto done) { camera->configure(clock.now() + 5s, done); }); }
  drivers::Result<Done> activate() { return loop.call<Done>([&](auto done) { camera->activate(clock.now() + 5s, done); }); }
  drivers::Result<Done> start(CollectingSink& sink, double hz) {
    return loop.call<Done>([&](auto done) { camera->start_stream({hz}, sink, clock.now() + 5s, done); });
  }
  drivers::Result<drivers::StreamStats> stop() {
    return loop.call<drivers::StreamStats>([&](auto done) { camera->stop_stream(clock.now() + 5s, done); });
  }

  SteadyClock clock;
  sim::ThermalScene scene;
  sim::SimulatedGigECamera device;
  test::EventLoop loop;
  std::optional<drivers::AravisCamera> camera;
  std::atomic<int> faults{0};
  std::atomic<int> fault_status{0};
};

}  // namespace

TEST_CASE("Camera: configured over GigE Vision, features recorded, frames streamed without loss", "[camera]") {
  CollectingSink sink;
  CameraCell cell;
  REQUIRE(cell.configure().ok());
  const auto recorded = cell.camera->recorded_features();
  CHECK(recorded.at("IRFormat") == "TemperatureLinear10mK");
  CHECK(recorded.at("PixelFormat") == "Mono16");
  CHECK(recorded.at("DeviceSerialNumber") == "THERMOCELL-SIM");
  REQUIRE(cell.activate().ok());

  REQUIRE(cell.start(sink, stream_hz(100)).ok());
  REQUIRE(eventually([&] { return sink.frames() >= 60; }, scaled(3000ms)));
  const auto stats = cell.stop();
  REQUIRE(stats.ok());
  CHECK(stats.value().lost == 0);
  CHECK(stats.value().incomplete == 0);
  CHECK(sink.lost == 0);
  CHECK(sink.width == 640);
  const std::lock_guard lock(sink.mutex);
  for (std::size_t i = 1; i < sink.ids.size(); ++i) {
    INFO("frame " << i);
    CHECK(sink.ids[i] == (sink.ids[i - 1] == 65535 ? 1 : sink.ids[i - 1] + 1));
    CHECK(sink.times[i] > sink.times[i - 1]);
  }
  // The rendered scene, not a test pattern: the plate at ambient, swinging with the
  // lamps by their 0.65 K (65 counts) amplitude, plus the warm-up.
  for (std::uint16_t c : sink.centre) {
    CHECK(c > sim::ThermalScene::kAmbientCounts - 100);
    CHECK(c < sim::ThermalScene::kAmbientCounts + 3000);
  }
  // The frame times map the camera's clock at the nominal rate (1 on the steady
  // clock). Aravis' fake camera stamps frames on its own schedule, which runs ahead of
  // what it sends when the machine is loaded (ASan), so only the rate delivered is
  // checked against the rate asked: at most 15 % above it and at least 60 % of it.
  // A loaded machine delivers less (84.8 frames/s once under ASan with the whole
  // suite running beside it), so the floor is loose.
  const double span = sink.times.back() - sink.times.front();
  CHECK(cell.camera->statistics().clock_rate == 1.0);
  CHECK(sink.unstamped == 0);
  const double delivered = static_cast<double>(sink.ids.size() - 1) / span;
  CHECK(delivered > stream_hz(60));
  CHECK(delivered < stream_hz(115));
}

TEST_CASE("Camera: a feature the camera does not have fails configure and names it", "[camera]") {
  config::CameraConfig c = camera_config();
  c.features.push_back({"NoSuchFeature", "1"});
  CameraCell cell(c);
  const auto r = cell.configure();
  REQUIRE_FALSE(r.ok());
  CHECK_THAT(r.error().detail, Catch::Contains("NoSuchFeature"));
  CHECK(cell.camera->state() == drivers::LifecycleState::Error);
}

TEST_CASE("Camera: lost stream packets without resend are reported frames, never skipped", "[camera]") {
  config::CameraConfig c = camera_config();
  c.packet_resend = false;
  CollectingSink sink;
  CameraCell cell(c);
  cell.device.set_packet_loss(0.002);  // about one frame in three loses a packet (470 packets a frame)
  REQUIRE(cell.configure().ok());
  REQUIRE(cell.activate().ok());
  REQUIRE(cell.start(sink, stream_hz(100)).ok());
  REQUIRE(eventually([&] { return sink.lost >= 5; }, scaled(3000ms)));
  const auto stats = cell.stop();
  REQUIRE(stats.ok());
  CHECK(stats.value().lost + stats.value().incomplete >= 5);
}

TEST_CASE("Camera: frames of another size than configured are dropped and counted, never read past their end", "[camera]") {
  CollectingSink sink;
  CameraCell cell;
  REQUIRE(cell.configure().ok());
  REQUIRE(cell.activate().ok());
  REQUIRE(cell.start(sink, stream_hz(50)).ok());
  REQUIRE(eventually([&] { return sink.frames() >= 5; }, scaled(3000ms)));
  cell.device.set_region_width(cell.scene.width() / 2);
  REQUIRE(eventually([&] { return sink.lost >= 5; }, scaled(3000ms)));
  cell.device.set_region_width(0);
  const std::size_t before = sink.frames();
  REQUIRE(eventually([&] { return sink.frames() >= before + 5; }, scaled(3000ms)));
  const auto stats = cell.stop();
  REQUIRE(stats.ok());
  CHECK(stats.value().malformed >= 5);
  const std::lock_guard lock(sink.mutex);
  CHECK(sink.narrowest == cell.scene.width());  // no frame of the other width reached the sink
}

TEST_CASE("Camera: a camera that vanishes fails the stream, then comes back with its configuration", "[camera]") {
  CollectingSink sink;
  CollectingSink again;
  CameraCell cell;
  REQUIRE(cell.configure().ok());
  REQUIRE(cell.activate().ok());
  REQUIRE(cell.start(sink, stream_hz(100)).ok());
  REQUIRE(eventually([&] { return sink.frames() >= 10; }, scaled(3000ms)));
  cell.device.stop();
  REQUIRE(eventually([&] { return cell.faults > 0; }, scaled(5000ms)));
  CHECK(cell.fault_status == static_cast<int>(FaultStatus::Disconnected));
  CHECK(sink.lost >= 1);
  CHECK(cell.camera->state() == drivers::LifecycleState::Error);
  cell.device.start();
  // The reconnect is counted on the camera's thread a moment before the driver
  // reports itself Inactive on the loop: wait for both.
  REQUIRE(eventually([&] { return cell.camera->statistics().reconnects == 1; }, scaled(15000ms)));
  CHECK(eventually([&] { return cell.camera->state() == drivers::LifecycleState::Inactive; }, scaled(2000ms)));
  CHECK(cell.camera->recorded_features().at("IRFormat") == "TemperatureLinear10mK");
  REQUIRE(cell.activate().ok());
  REQUIRE(cell.start(again, stream_hz(100)).ok());
  CHECK(eventually([&] { return again.frames() >= 10; }, scaled(3000ms)));
  CHECK(cell.stop().ok());
}

TEST_CASE("Camera: frames averaged for laser spot detection", "[camera]") {
  CameraCell cell;
  REQUIRE(cell.configure().ok());
  REQUIRE(cell.activate().ok());
  const auto r = cell.loop.call<drivers::AveragedFrame>(
      [&](auto done) { cell.camera->grab_average(8, cell.clock.now() + 5s, done); });
  REQUIRE(r.ok());
  const drivers::AveragedFrame& f = r.value();
  CHECK(f.frames == 8);
  CHECK(f.width == 640);
  CHECK(f.height == 512);
  CHECK(f.last > f.first);
  const float centre = f.pixels[static_cast<std::size_t>(256) * 640 + 320];
  CHECK(centre > sim::ThermalScene::kAmbientCounts - 100);
}

TEST_CASE("Camera: making the camera safe ends a grab in progress, and the next grab works", "[camera]") {
  CameraCell cell;
  REQUIRE(cell.configure().ok());
  REQUIRE(cell.activate().ok());
  // An abort during reference points: the grab waits for frames that no longer
  // come (every packet lost), and the sequencer makes the camera safe.
  cell.device.set_packet_loss(1.0);
  std::promise<drivers::Result<drivers::AveragedFrame>> grabbed;
  cell.loop.run([&] {
    cell.camera->grab_average(8, cell.clock.now() + 60s, [&](auto r) { grabbed.set_value(std::move(r)); });
  });
  std::this_thread::sleep_for(100ms);
  REQUIRE(cell.loop.call<drivers::Done>([&](auto done) { cell.camera->make_safe(cell.clock.now() + 5s, done); }).ok());
  auto first = grabbed.get_future();
  REQUIRE(first.wait_for(2s) == std::future_status::ready);
  const auto r = first.get();
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().status == FaultStatus::Cancelled);
  // The Reset and the resumed field after it: not "busy".
  cell.device.set_packet_loss(0.0);
  REQUIRE(cell.activate().ok());
  const auto again = cell.loop.call<drivers::AveragedFrame>(
      [&](auto done) { cell.camera->grab_average(4, cell.clock.now() + 5s, done); });
  INFO((again.ok() ? std::string("ok") : again.error().to_string()));
  CHECK(again.ok());
}

TEST_CASE("Camera: Aravis' in-process fake camera streams through the same driver, no network", "[camera]") {
  const SteadyClock clock;
  test::EventLoop loop;
  config::CameraConfig c = camera_config();
  c.device = "Fake_1";
  c.discovery = true;
  c.features.clear();
  CollectingSink sink;
  drivers::AravisCamera camera(loop.io(), c, 640, 512, clock);
  REQUIRE(loop.call<Done>([&](auto done) { camera.configure(clock.now() + 5s, done); }).ok());
  REQUIRE(loop.call<Done>([&](auto done) { camera.activate(clock.now() + 5s, done); }).ok());
  REQUIRE(loop.call<Done>([&](auto done) { camera.start_stream({100}, sink, clock.now() + 5s, done); }).ok());
  REQUIRE(eventually([&] { return sink.frames() >= 20; }, scaled(3000ms)));
  const auto stats = loop.call<drivers::StreamStats>([&](auto done) { camera.stop_stream(clock.now() + 5s, done); });
  REQUIRE(stats.ok());
  CHECK(stats.value().lost == 0);
  CHECK(sink.lost == 0);
  loop.stop();
}

TEST_CASE("Camera: a serial number without discovery is a configuration error that says what to set", "[camera]") {
  const SteadyClock clock;
  test::EventLoop loop;
  config::CameraConfig c = camera_config();
  c.device = "FLIR-12345";
  drivers::AravisCamera camera(loop.io(), c, 640, 512, clock);
  const auto r = loop.call<Done>([&](auto done) { camera.configure(clock.now() + 5s, done); });
  REQUIRE_FALSE(r.ok());
  CHECK_THAT(r.error().detail, Catch::Contains("camera.discovery: true"));
  loop.stop();
}
