#include "sim/scene/simulated_camera.hpp"

#include <arv.h>
#include <unistd.h>

#include <fstream>

#include "core/error.hpp"
#include "core/logging.hpp"

namespace thermocell::sim {
namespace {

// Registers of the added features, in the fake camera's memory above Aravis' own.
constexpr const char* kThermalFeatures = R"(
	<!-- Thermal camera features added by thermocell (sim/scene/simulated_camera.cpp) -->
	<Category Name="ThermalControl" NameSpace="Custom">
		<pFeature>IRFormat</pFeature>
	</Category>
	<Enumeration Name="IRFormat" NameSpace="Custom">
		<EnumEntry Name="Radiometric" NameSpace="Custom"><Value>0</Value></EnumEntry>
		<EnumEntry Name="TemperatureLinear100mK" NameSpace="Custom"><Value>1</Value></EnumEntry>
		<EnumEntry Name="TemperatureLinear10mK" NameSpace="Custom"><Value>2</Value></EnumEntry>
		<pValue>IRFormatRegister</pValue>
	</Enumeration>
	<IntReg Name="IRFormatRegister" NameSpace="Custom">
		<Address>0xf000</Address>
		<Length>4</Length>
		<AccessMode>RW</AccessMode>
		<pPort>Device</pPort>
		<Sign>Unsigned</Sign>
		<Endianess>BigEndian</Endianess>
	</IntReg>
)";

void fill_pattern(ArvBuffer* buffer, void* self, guint32, guint32, ArvPixelFormat) {
  static_cast<SimulatedGigECamera*>(self)->render_into(buffer);
}

}  // namespace

std::string thermal_genicam_xml() {
  ArvFakeCamera* probe = arv_fake_camera_new("probe");
  std::size_t size = 0;
  const char* raw = arv_fake_camera_get_genicam_xml(probe, &size);
  std::string xml(raw, size);
  g_object_unref(probe);
  const auto end = xml.rfind("</RegisterDescription>");
  const auto root = xml.find("<pFeature>DeviceControl</pFeature>");
  if (end == std::string::npos || root == std::string::npos) {
    throw Error("Aravis' fake camera XML has an unexpected shape; cannot add the thermal features");
  }
  xml.insert(end, kThermalFeatures);
  xml.insert(root, "<pFeature>ThermalControl</pFeature>\n\t\t");
  return xml;
}

SimulatedGigECamera::SimulatedGigECamera(ThermalScene& scene, const Clock& clock, std::string address, std::string serial)
    : scene_(scene), clock_(clock), address_(std::move(address)), serial_(std::move(serial)) {
  const auto one_second = std::chrono::duration_cast<Clock::duration>(std::chrono::seconds(1));
  clock_scale_ = 1.0 / std::chrono::duration<double>(clock_.real_wait(one_second)).count();
  genicam_file_ = std::filesystem::temp_directory_path() /
                  ("thermocell-camera-" + std::to_string(::getpid()) + "-" + serial_ + ".xml");
  std::ofstream(genicam_file_) << thermal_genicam_xml();
}

SimulatedGigECamera::~SimulatedGigECamera() {
  stop();
  std::error_code ignored;
  std::filesystem::remove(genicam_file_, ignored);
}

void SimulatedGigECamera::start() {
  if (camera_ != nullptr) return;
  ArvGvFakeCamera* camera = arv_gv_fake_camera_new_full(address_.c_str(), serial_.c_str(), genicam_file_.c_str());
  if (camera == nullptr || !arv_gv_fake_camera_is_running(camera)) {
    if (camera != nullptr) g_object_unref(camera);
    throw Error("simulated camera: cannot serve GigE Vision on " + address_ +
                " (GVCP port 3956 taken by another camera simulator?)");
  }
  ArvFakeCamera* fake = arv_gv_fake_camera_get_fake_camera(camera);
  // The sensor the scene renders: the true camera's size, Mono16.
  arv_fake_camera_write_register(fake, ARV_FAKE_CAMERA_REGISTER_SENSOR_WIDTH, static_cast<guint32>(scene_.width()));
  arv_fake_camera_write_register(fake, ARV_FAKE_CAMERA_REGISTER_SENSOR_HEIGHT, static_cast<guint32>(scene_.height()));
  arv_fake_camera_set_fill_pattern(fake, fill_pattern, this);
  g_object_set(camera, "gvsp-lost-ratio", packet_loss_, nullptr);
  camera_ = camera;
  // Acquisition starts, seen from the register the fake camera's thread sets: a new
  // acquisition starts the exposure schedule again (render_into).
  watching_ = true;
  watcher_ = std::thread([this, fake] {
    bool acquiring = false;
    while (watching_) {
      const bool now = arv_fake_camera_get_acquisition_status(fake) != 0;
      if (now && !acquiring) acquisitions_.fetch_add(1);
      acquiring = now;
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  });
  logging::get("sim.camera")->info("simulated GigE Vision camera {} on {}", serial_, address_);
}

void SimulatedGigECamera::stop() {
  if (camera_ == nullptr) return;
  watching_ = false;
  if (watcher_.joinable()) watcher_.join();
  g_object_unref(static_cast<ArvGvFakeCamera*>(camera_));
  camera_ = nullptr;
}

void SimulatedGigECamera::set_packet_loss(double ratio) {
  packet_loss_ = ratio;
  if (camera_ != nullptr) g_object_set(static_cast<ArvGvFakeCamera*>(camera_), "gvsp-lost-ratio", ratio, nullptr);
}

void SimulatedGigECamera::set_region_width(int width) {
  if (camera_ == nullptr) return;
  ArvFakeCamera* fake = arv_gv_fake_camera_get_fake_camera(static_cast<ArvGvFakeCamera*>(camera_));
  arv_fake_camera_write_register(fake, ARV_FAKE_CAMERA_REGISTER_WIDTH, static_cast<guint32>(width > 0 ? width : scene_.width()));
}

void SimulatedGigECamera::render_into(void* arv_buffer) {
  auto* buffer = static_cast<ArvBuffer*>(arv_buffer);
  // While the fake camera fills it, the buffer reports no received size yet; its
  // allocation is the camera's payload, which Width x Height x 2 must fit.
  auto* pixels = static_cast<std::uint16_t*>(const_cast<void*>(arv_buffer_get_data(buffer, nullptr)));
  const std::size_t payload = arv_fake_camera_get_payload(arv_gv_fake_camera_get_fake_camera(static_cast<ArvGvFakeCamera*>(camera_)));
  const int width = static_cast<int>(arv_buffer_get_image_width(buffer));
  const int height = static_cast<int>(arv_buffer_get_image_height(buffer));
  if (pixels == nullptr || arv_buffer_get_image_pixel_format(buffer) != ARV_PIXEL_FORMAT_MONO_16 ||
      payload < static_cast<std::size_t>(width) * height * 2) {
    return;  // the driver configures Mono16; anything else stays Aravis' test pattern
  }
  // The exposure this frame stands for, on the sensor's own clock. A camera exposes
  // on a steady schedule and buffers frames when its link or host is slow; Aravis'
  // fake camera instead skips an exposure when its thread runs late (a loaded
  // host), which would look like a frame missing without a frame-id gap. So frames
  // follow one another by the frame period, stamped and rendered at their
  // exposure time. A new acquisition, a new frame period or a lag beyond
  // kMaxExposureLag starts the schedule again at now.
  ArvFakeCamera* fake = arv_gv_fake_camera_get_fake_camera(static_cast<ArvGvFakeCamera*>(camera_));
  guint32 period_us = 0;
  arv_fake_camera_read_register(fake, ARV_FAKE_CAMERA_REGISTER_ACQUISITION_FRAME_PERIOD_US, &period_us);
  const std::uint64_t now_ns = arv_buffer_get_timestamp(buffer);
  std::uint64_t exposure_ns = now_ns;
  const std::uint64_t acquisition = acquisitions_.load();
  if (period_us == period_us_ && acquisition == acquisition_ && last_exposure_ns_ != 0) {
    const std::uint64_t next = last_exposure_ns_ + std::uint64_t{period_us} * 1000;
    const auto max_lag_ns = static_cast<std::uint64_t>(std::chrono::nanoseconds(kMaxExposureLag).count());
    if (next <= now_ns && now_ns - next <= max_lag_ns) exposure_ns = next;
  }
  period_us_ = period_us;
  acquisition_ = acquisition;
  last_exposure_ns_ = exposure_ns;
  arv_buffer_set_timestamp(buffer, exposure_ns);
  const auto lag = std::chrono::nanoseconds(now_ns - exposure_ns);
  const Clock::duration lag_on_clock = std::chrono::duration_cast<Clock::duration>(lag * clock_scale_);
  scene_.render(clock_.now() - lag_on_clock, pixels, width, height, static_cast<std::size_t>(width));
  ++frames_;
}

}  // namespace thermocell::sim
