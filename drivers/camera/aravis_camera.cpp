#include "drivers/camera/aravis_camera.hpp"

#include <arpa/inet.h>
#include <arv.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <boost/asio/post.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>

#include "core/logging.hpp"

#if defined(__SANITIZE_THREAD__)
#include <sanitizer/tsan_interface.h>
#endif

namespace {

// Aravis fills a buffer on its stream thread and hands it to the camera thread
// through a GLib queue, whose futex locking ThreadSanitizer cannot see (Debian
// builds GLib and Aravis without it): every read of the pixels showed as a race.
// Under ThreadSanitizer the handover is told to it, a release when the stream
// thread is done with the buffer and an acquire when the camera thread pops it;
// elsewhere the stream has no callback and the acquire is nothing.
#if defined(__SANITIZE_THREAD__)
void stream_callback(void*, ArvStreamCallbackType type, ArvBuffer* buffer) {
  if (type == ARV_STREAM_CALLBACK_TYPE_BUFFER_DONE && buffer != nullptr) __tsan_release(buffer);
}
constexpr ArvStreamCallback kStreamCallback = stream_callback;
void taken_over(ArvBuffer* buffer) { __tsan_acquire(buffer); }
#else
constexpr ArvStreamCallback kStreamCallback = nullptr;
void taken_over(ArvBuffer*) {}
#endif

}  // namespace

namespace thermocell::drivers {
namespace {

ArvCamera* cam(void* p) { return static_cast<ArvCamera*>(p); }
ArvStream* stm(void* p) { return static_cast<ArvStream*>(p); }

std::string take(GError*& e) {
  std::string message = e != nullptr ? e->message : "unknown error";
  g_clear_error(&e);
  return message;
}

bool is_ipv4(const std::string& s) {
  in_addr a{};
  return inet_pton(AF_INET, s.c_str(), &a) == 1;
}

// The local address and path MTU towards `camera_ip`, from a connected UDP socket
// (nothing is sent): how a camera is opened by address without any discovery.
bool route_to(const std::string& camera_ip, std::string& local_ip, int& mtu) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return false;
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(3956);  // GVCP
  inet_pton(AF_INET, camera_ip.c_str(), &to.sin_addr);
  bool ok = ::connect(fd, reinterpret_cast<sockaddr*>(&to), sizeof(to)) == 0;
  sockaddr_in local{};
  socklen_t length = sizeof(local);
  ok = ok && getsockname(fd, reinterpret_cast<sockaddr*>(&local), &length) == 0;
  char text[INET_ADDRSTRLEN] = {};
  if (ok) inet_ntop(AF_INET, &local.sin_addr, text, sizeof(text));
  local_ip = text;
  socklen_t mtu_length = sizeof(mtu);
  if (getsockopt(fd, IPPROTO_IP, IP_MTU, &mtu, &mtu_length) != 0) mtu = 1500;
  ::close(fd);
  return ok;
}

long rmem_max() {
  std::ifstream in("/proc/sys/net/core/rmem_max");
  long value = 0;
  in >> value;
  return value;
}

void on_control_lost(ArvDevice*, gpointer flag) { static_cast<std::atomic<bool>*>(flag)->store(true); }

// GigE Vision 1.x block ids are 16 bits and wrap 65535 -> 1 (0 is never used);
// extended ids (GigE Vision 2) count on.
std::uint64_t next_frame_id(std::uint64_t last) { return last == 65535 ? 1 : last + 1; }

}  // namespace

AravisCamera::AravisCamera(boost::asio::io_context& io, config::CameraConfig config, int width, int height,
                           const Clock& clock)
    : io_(io), config_((config.check(), std::move(config))), width_(width), height_(height), clock_(clock) {
  thread_ = std::thread([this] { camera_thread(); });
}

AravisCamera::~AravisCamera() {
  {
    const std::lock_guard lock(mutex_);
    quit_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void AravisCamera::post_to_camera(std::function<void()> task) {
  {
    const std::lock_guard lock(mutex_);
    tasks_.push_back(std::move(task));
  }
  wake_.notify_all();
}

template <class T>
void AravisCamera::reply(Completion<T> done, Result<T> result) {
  boost::asio::post(io_, [done = std::move(done), result = std::move(result)]() mutable { done(std::move(result)); });
}

// ---- camera thread ----

void AravisCamera::camera_thread() {
  for (;;) {
    std::deque<std::function<void()>> tasks;
    {
      std::unique_lock lock(mutex_);
      if (!streaming_ && !averaging_ && !reconnecting_) {
        wake_.wait(lock, [&] { return quit_ || !tasks_.empty(); });
      }
      if (quit_) break;
      tasks.swap(tasks_);
    }
    for (auto& task : tasks) task();
    if (camera_ != nullptr && control_lost_.exchange(false)) lost_camera("control lost (the camera stopped answering GVCP)");
    if (streaming_ || averaging_) pump_stream();
    if (reconnecting_ && std::chrono::steady_clock::now() >= next_reconnect_) {
      std::string why;
      if (open(why)) {
        reconnecting_ = false;
        reconnect_backoff_.reset();
        {
          const std::lock_guard lock(stats_mutex_);
          ++stats_.reconnects;
        }
        boost::asio::post(io_, [this] { recovered(); });
        logging::get("camera")->info("camera {} back, configuration restored; waiting to be activated", config_.device);
      } else {
        next_reconnect_ = std::chrono::steady_clock::now() + reconnect_backoff_.next();
      }
    }
    if (reconnecting_ && !streaming_) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  close();
}

// The camera by IP address (on the route's interface, whose MTU bounds the packet
// size), or by id with discovery; nothing, with why, when none answers.
void* AravisCamera::connect(std::string& why, int& mtu) {
  GError* e = nullptr;
  ArvCamera* camera = nullptr;
  if (is_ipv4(config_.device)) {
    std::string local;
    if (!route_to(config_.device, local, mtu)) {
      why = "no route to " + config_.device;
      return nullptr;
    }
    GInetAddress* interface_address = g_inet_address_new_from_string(local.c_str());
    GInetAddress* device_address = g_inet_address_new_from_string(config_.device.c_str());
    ArvDevice* device = arv_gv_device_new(interface_address, device_address, &e);
    g_object_unref(interface_address);
    g_object_unref(device_address);
    if (device == nullptr) {
      why = "no GigE Vision camera answers at " + config_.device + ": " + take(e);
      return nullptr;
    }
    camera = arv_camera_new_with_device(device, &e);
    g_object_unref(device);
  } else if (config_.discovery) {
    // Aravis' in-process fake camera ("Fake_1"), for tests without any network.
    if (config_.device.rfind("Fake_", 0) == 0) arv_enable_interface("Fake");
    arv_update_device_list();
    camera = arv_camera_new(config_.device.c_str(), &e);
  } else {
    why = "'" + config_.device + "' is not an IP address; opening by serial number or id needs camera.discovery: true";
    return nullptr;
  }
  if (camera == nullptr) why = "cannot open camera '" + config_.device + "': " + take(e);
  return camera;
}

// Packet size: explicit and never above the path MTU (IP 20 + UDP 8 bytes), or
// negotiated; 0 for a camera that is not GigE Vision. False, with why, when refused.
bool AravisCamera::set_packet_size(int mtu, unsigned& packet, std::string& why) {
  GError* e = nullptr;
  ArvCamera* camera = cam(camera_);
  packet = 0;
  if (!ARV_IS_GV_DEVICE(arv_camera_get_device(camera))) return true;
  const int path_limit = mtu - 28;
  if (config_.packet_size_bytes > 0) {
    const int wanted = std::min(config_.packet_size_bytes, path_limit);
    if (wanted < config_.packet_size_bytes) {
      logging::get("camera")->warn("packet size {} above the path MTU {}; using {}", config_.packet_size_bytes, mtu, wanted);
    }
    arv_camera_gv_set_packet_size(camera, wanted, &e);
    if (e != nullptr) {
      why = "packet size " + std::to_string(wanted) + ": " + take(e);
      return false;
    }
    packet = static_cast<unsigned>(wanted);
    return true;
  }
  packet = arv_camera_gv_auto_packet_size(camera, &e);
  if (e != nullptr || packet == 0 || static_cast<int>(packet) > path_limit) {
    // Negotiation failed: the size every GigE path carries.
    if (e != nullptr) g_clear_error(&e);
    packet = 1400;
    arv_camera_gv_set_packet_size(camera, static_cast<gint>(packet), &e);
    if (e != nullptr) {
      why = "fallback packet size 1400: " + take(e);
      return false;
    }
  }
  return true;
}

// The record of what the camera runs with, read back from it.
void AravisCamera::record_setup(unsigned packet) {
  GError* e = nullptr;
  ArvCamera* camera = cam(camera_);
  ArvDevice* device = arv_camera_get_device(camera);
  std::map<std::string, std::string> recorded;
  recorded["DeviceModelName"] = arv_camera_get_model_name(camera, nullptr) ? arv_camera_get_model_name(camera, nullptr) : "";
  recorded["DeviceSerialNumber"] =
      arv_camera_get_device_serial_number(camera, nullptr) ? arv_camera_get_device_serial_number(camera, nullptr) : "";
  recorded["PixelFormat"] = "Mono16";
  recorded["Width"] = std::to_string(width_);
  recorded["Height"] = std::to_string(height_);
  recorded["PacketSize"] = std::to_string(packet);
  for (const auto& [name, value] : config_.features) {
    const char* read_back = arv_device_get_string_feature_value(device, name.c_str(), &e);
    recorded[name] = e == nullptr && read_back != nullptr ? read_back : value;
    if (e != nullptr) g_clear_error(&e);
  }
  const std::lock_guard lock(stats_mutex_);
  recorded_ = std::move(recorded);
  stats_.packet_size = packet;
  stats_.socket_buffer_bytes = config_.socket_buffer_bytes;
}

bool AravisCamera::open(std::string& why) {
  close();
  int mtu = 1500;
  ArvCamera* camera = cam(connect(why, mtu));
  if (camera == nullptr) return false;
  camera_ = camera;
  ArvDevice* device = arv_camera_get_device(camera);
  control_lost_ = false;
  control_lost_handler_ = g_signal_connect(device, "control-lost", G_CALLBACK(on_control_lost), &control_lost_);

  GError* e = nullptr;
  const auto fail = [&](const std::string& what) {
    why = e != nullptr ? what + ": " + take(e) : what;
    close();
    return false;
  };
  arv_camera_set_pixel_format(camera, ARV_PIXEL_FORMAT_MONO_16, &e);
  if (e != nullptr) return fail("Mono16 refused");
  arv_camera_set_region(camera, 0, 0, width_, height_, &e);
  if (e != nullptr) return fail("region " + std::to_string(width_) + "x" + std::to_string(height_) + " refused");
  for (const auto& [name, value] : config_.features) {
    arv_device_set_features_from_string(device, (name + "=" + value).c_str(), &e);
    if (e != nullptr) return fail("feature " + name + "=" + value);
  }
  unsigned packet = 0;
  if (std::string refused; !set_packet_size(mtu, packet, refused)) return fail(refused);
  ArvStream* stream = arv_camera_create_stream(camera, kStreamCallback, nullptr, &e);
  if (stream == nullptr) return fail("cannot create the stream");
  stream_ = stream;
  if (ARV_IS_GV_STREAM(stream)) {
    g_object_set(stream, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_FIXED, "socket-buffer-size",
                 config_.socket_buffer_bytes, "packet-resend",
                 config_.packet_resend ? ARV_GV_STREAM_PACKET_RESEND_ALWAYS : ARV_GV_STREAM_PACKET_RESEND_NEVER, nullptr);
    const long limit = rmem_max();
    if (limit > 0 && limit < config_.socket_buffer_bytes) {
      logging::get("camera")->warn(
          "net.core.rmem_max is {} bytes, below camera.socket_buffer_bytes {}: the kernel caps the buffer and frames "
          "may be lost; run sysctl -w net.core.rmem_max={}",
          limit, config_.socket_buffer_bytes, config_.socket_buffer_bytes);
    }
  }
  const gint payload = arv_camera_get_payload(camera, &e);
  if (e != nullptr) return fail("payload size");
  for (int i = 0; i < config_.buffer_count; ++i) arv_stream_push_buffer(stream, arv_buffer_new(static_cast<std::size_t>(payload), nullptr));
  record_setup(packet);
  return true;
}

void AravisCamera::close() {
  if (camera_ != nullptr && streaming_) arv_camera_stop_acquisition(cam(camera_), nullptr);
  if (stream_ != nullptr) {
    g_object_unref(stm(stream_));
    stream_ = nullptr;
  }
  if (camera_ != nullptr) {
    ArvDevice* device = arv_camera_get_device(cam(camera_));
    if (control_lost_handler_ != 0) g_signal_handler_disconnect(device, control_lost_handler_);
    control_lost_handler_ = 0;
    g_object_unref(cam(camera_));
    camera_ = nullptr;
  }
}

void AravisCamera::lost_camera(const std::string& why) {
  const Fault e = error(FaultStatus::Disconnected, "camera " + config_.device + ": " + why);
  logging::get("camera")->error("{}; the current field fails, reconnecting", e.to_string());
  if (streaming_ && sink_ != nullptr) {
    const std::uint64_t expected = last_frame_id_ ? next_frame_id(*last_frame_id_) : 0;
    sink_->on_frame_lost(expected, 0);
  }
  fail_average(e);
  streaming_ = false;
  sink_ = nullptr;
  // The sequencer hears of it first: tearing down a vanished camera waits for
  // Aravis' GVCP timeouts.
  boost::asio::post(io_, [this, e] { raise_fault(e); });
  const auto started = std::chrono::steady_clock::now();
  close();
  logging::get("camera")->debug("camera torn down in {:.0f} ms",
                                std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - started).count());
  reconnecting_ = true;
  next_reconnect_ = std::chrono::steady_clock::now() + reconnect_backoff_.next();
}

void AravisCamera::fail_average(const Fault& e) {
  if (averaging_ && average_done_) reply<AveragedFrame>(std::move(average_done_), e);
  average_done_ = nullptr;
  averaging_ = false;
}

void AravisCamera::flush_stream() {
  // Frames the camera sent before the last acquisition stopped land in the queue
  // after it; they belong to the previous grab (another laser point, the lamps in
  // another state) and must not open this one.
  std::uint64_t stale = 0;
  while (ArvBuffer* buffer = arv_stream_try_pop_buffer(stm(stream_))) {
    arv_stream_push_buffer(stm(stream_), buffer);
    ++stale;
  }
  if (stale > 0) logging::get("camera")->debug("{} frame(s) of the previous acquisition discarded", stale);
  // Frame timeouts count from this acquisition's start, not from an earlier one
  // that ended with the camera gone.
  consecutive_timeouts_ = 0;
}

void AravisCamera::pump_stream() {
  ArvBuffer* buffer = arv_stream_timeout_pop_buffer(stm(stream_), 20'000);  // 20 ms: tasks stay responsive
  if (buffer == nullptr) {
    const auto now = std::chrono::steady_clock::now();
    if (averaging_ && now > average_deadline_) {
      arv_camera_stop_acquisition(cam(camera_), nullptr);
      fail_average(error(FaultStatus::Timeout, "averaging: " + std::to_string(average_got_) + " of " +
                                                    std::to_string(average_wanted_) + " frames before the deadline"));
      return;
    }
    // Repeated pop timeouts while frames are due: the camera froze.
    consecutive_timeouts_ += 20;
    if (consecutive_timeouts_ >= 3 * config_.frame_timeout_ms) {
      lost_camera("no frame for " + std::to_string(consecutive_timeouts_) + " ms");
    }
    return;
  }
  consecutive_timeouts_ = 0;
  taken_over(buffer);
  on_buffer(buffer);
  if (stream_ != nullptr) arv_stream_push_buffer(stm(stream_), buffer);
}

void AravisCamera::fit_clock(double device_s, double host_s) {
  if (fit_n_ == 0) {
    fit_device0_ = device_s;
    fit_host0_ = host_s;
  }
  const double x = device_s - fit_device0_, y = host_s - fit_host0_;
  fit_n_ += 1;
  fit_sx_ += x;
  fit_sy_ += y;
  fit_sxx_ += x * x;
  fit_sxy_ += x * y;
  fit_syy_ += y * y;
}

void AravisCamera::on_buffer(void* raw) {
  auto* buffer = static_cast<ArvBuffer*>(raw);
  const std::uint64_t id = arv_buffer_get_frame_id(buffer);
  const ArvBufferStatus status = arv_buffer_get_status(buffer);
  const double host_s = to_seconds(clock_.now());
  StreamStats s;
  {
    const std::lock_guard lock(stats_mutex_);
    s = stats_.stream;
  }
  // Frame-id gaps: every frame not delivered is reported, never skipped silently.
  if (last_frame_id_ && id != next_frame_id(*last_frame_id_)) {
    const std::uint64_t expected = next_frame_id(*last_frame_id_);
    const std::uint64_t missing = id > expected ? id - expected : id + 65535 - expected;
    s.lost += missing;
    if (sink_ != nullptr && streaming_) sink_->on_frame_lost(expected, id);
  }
  // The sink sees ids that keep counting across the 16-bit wrap, so "next = last + 1"
  // holds for it whatever the camera's counter did.
  unwrapped_id_ = last_frame_id_ ? unwrapped_id_ + (id > *last_frame_id_ ? id - *last_frame_id_ : id + 65535 - *last_frame_id_) : id;
  last_frame_id_ = id;
  // The buffer's own leader says what it holds; a camera that answers with another
  // region or pixel format than configured (or a payload shorter than its leader
  // claims) would be read past its end. Such a frame is lost, and named in the log.
  std::size_t size = 0;
  const auto* pixels = static_cast<const std::uint16_t*>(arv_buffer_get_data(buffer, &size));
  const int width = static_cast<int>(arv_buffer_get_image_width(buffer));
  const int height = static_cast<int>(arv_buffer_get_image_height(buffer));
  const bool well_formed = status == ARV_BUFFER_STATUS_SUCCESS && pixels != nullptr && width == width_ &&
                           height == height_ && arv_buffer_get_image_pixel_format(buffer) == ARV_PIXEL_FORMAT_MONO_16 &&
                           size >= static_cast<std::size_t>(width_) * static_cast<std::size_t>(height_) * 2;
  if (status == ARV_BUFFER_STATUS_SUCCESS && !well_formed) {
    ++s.malformed;
    if (std::uint64_t held = 0; malformed_log_.allow(held)) {
      logging::get("camera")->warn("camera {}: frame {} is {}x{} in pixel format 0x{:08x} with {} bytes, expected {}x{} Mono16 "
                                   "({} bytes); dropped ({} more since the last message)",
                                   config_.device, id, width, height, arv_buffer_get_image_pixel_format(buffer), size, width_,
                                   height_, static_cast<std::size_t>(width_) * height_ * 2, held);
    }
  }
  if (!well_formed) {
    ++s.incomplete;
    if (sink_ != nullptr && streaming_) sink_->on_frame_lost(id, id);
    const std::lock_guard lock(stats_mutex_);
    stats_.stream = s;
    return;
  }
  ++s.frames;
  const std::uint64_t device_ns = arv_buffer_get_timestamp(buffer);
  const Clock::time_point host_time = device_ns != 0 ? device_to_host_time(device_ns, host_s) : clock_.now();
  // A copy for the live page, at most 5 times a second (steady time: what people see).
  if (const auto now = std::chrono::steady_clock::now(); now - live_copied_ >= std::chrono::milliseconds(200)) {
    live_copied_ = now;
    auto live = std::make_shared<LiveFrame>();
    live->width = width;
    live->height = height;
    live->frame_id = unwrapped_id_;
    live->pixels.assign(pixels, pixels + static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
    const std::lock_guard lock(stats_mutex_);
    live_frame_ = std::move(live);
  }
  if (streaming_ && sink_ != nullptr) {
    FrameView view;
    view.pixels = pixels;
    view.width = width;
    view.height = height;
    view.stride_px = static_cast<std::size_t>(width);
    view.frame_id = unwrapped_id_;
    view.device_timestamp_ns = device_ns;
    view.host_time = host_time;
    sink_->on_frame(view);
  }
  if (averaging_) add_to_average(pixels, width, height, host_time);
  const std::lock_guard lock(stats_mutex_);
  stats_.stream = s;
}

// Camera clock to daemon clock: host = offset + rate * device. The offset is the
// lower envelope of (pop time - rate * device), the frames that waited least
// between camera and driver; the rate is the clock's nominal ratio (1, or the
// simulated clock's scale) until 10 s and 200 frames allow a least-squares fit of
// the camera's drift. Lock-in times then follow the camera's steady timestamps,
// not the jitter of the pop.
Clock::time_point AravisCamera::device_to_host_time(std::uint64_t device_ns, double host_s) {
  const double device_s = static_cast<double>(device_ns) * 1e-9;
  fit_clock(device_s, host_s);
  double rate = nominal_rate_;
  const double det = fit_n_ * fit_sxx_ - fit_sx_ * fit_sx_;
  if (fit_n_ >= 200 && device_s - fit_device0_ >= 10 && det > 0) rate = (fit_n_ * fit_sxy_ - fit_sx_ * fit_sy_) / det;
  const double lag = (host_s - fit_host0_) - rate * (device_s - fit_device0_);
  envelope_ = fit_n_ == 1 ? lag : std::min(envelope_, lag);
  double mapped = fit_host0_ + envelope_ + rate * (device_s - fit_device0_);
  // The envelope only moves earlier, by the pop jitter: keep the times increasing.
  if (last_host_s_ && mapped <= *last_host_s_) mapped = *last_host_s_ + 1e-9;
  last_host_s_ = mapped;
  const double mean_lag = (fit_sy_ - rate * fit_sx_) / fit_n_;
  const std::lock_guard lock(stats_mutex_);
  stats_.clock_rate = rate;
  stats_.clock_offset_s = fit_host0_ + envelope_ - rate * fit_device0_;
  stats_.clock_residual_rms_s =
      std::sqrt(std::max(0.0, (fit_syy_ - 2 * rate * fit_sxy_ + rate * rate * fit_sxx_) / fit_n_ - mean_lag * mean_lag));
  return Clock::time_point(std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(mapped)));
}

// One more frame into the grab in progress; the last one stops the acquisition and
// hands the mean to the loop.
void AravisCamera::add_to_average(const std::uint16_t* pixels, int width, int height, Clock::time_point host_time) {
  const std::size_t n = static_cast<std::size_t>(width) * height;
  if (average_sum_.size() != n) average_sum_.assign(n, 0.0);
  for (std::size_t i = 0; i < n; ++i) average_sum_[i] += pixels[i];
  if (average_got_++ == 0) average_.first = host_time;
  average_.last = host_time;
  average_.width = width;
  average_.height = height;
  if (average_got_ != average_wanted_) return;
  averaging_ = false;
  arv_camera_stop_acquisition(cam(camera_), nullptr);
  average_.pixels.resize(n);
  for (std::size_t i = 0; i < n; ++i) average_.pixels[i] = static_cast<float>(average_sum_[i] / average_got_);
  average_.frames = average_got_;
  auto done = std::move(average_done_);
  boost::asio::post(io_, [done = std::move(done), frame = std::move(average_)]() mutable { done(std::move(frame)); });
  average_ = {};
}

void AravisCamera::set_frame_rate(double real_hz, std::string& why) {
  GError* e = nullptr;
  arv_camera_set_frame_rate(cam(camera_), real_hz, &e);
  if (e != nullptr) why = "frame rate " + std::to_string(real_hz) + " Hz refused: " + take(e);
}

// ---- the event loop's side ----

void AravisCamera::on_configure(Deadline deadline, Completion<> done) {
  (void)deadline;  // opening blocks inside Aravis with its own GVCP timeouts (a few hundred ms)
  post_to_camera([this, done = std::move(done)]() mutable {
    std::string why;
    reconnecting_ = false;
    if (!open(why)) {
      reply<Done>(std::move(done), error(FaultStatus::Disconnected, why));
      return;
    }
    logging::get("camera")->info("camera {} open: {}x{} Mono16, packet {} bytes, {} buffers", config_.device, width_,
                                 height_, statistics().packet_size, config_.buffer_count);
    reply<Done>(std::move(done), Done{});
  });
}

void AravisCamera::on_deactivate(Deadline deadline, Completion<> done) {
  stop_stream(deadline, [done = std::move(done)](Result<StreamStats>) { done(Done{}); });
}

void AravisCamera::start_stream(const StreamRequest& request, FrameSink& sink, Deadline, Completion<> done) {
  if (state() != LifecycleState::Active) {
    done(error(FaultStatus::InvalidState, std::string("stream in state ") + std::string(to_string(state()))));
    return;
  }
  // The camera runs in real time; the plan's rate is on the injected clock.
  const auto one_second = std::chrono::duration_cast<Clock::duration>(std::chrono::seconds(1));
  const double real_per_sim = std::chrono::duration<double>(clock_.real_wait(one_second)).count();
  const double real_hz = request.frame_rate_hz / real_per_sim;
  post_to_camera([this, real_hz, real_per_sim, &sink, done = std::move(done)]() mutable {
    if (camera_ == nullptr || streaming_ || averaging_) {
      reply<Done>(std::move(done), error(FaultStatus::InvalidState, camera_ == nullptr ? "no camera" : "already streaming"));
      return;
    }
    std::string why;
    set_frame_rate(real_hz, why);
    if (!why.empty()) {
      reply<Done>(std::move(done), error(FaultStatus::Refused, why));
      return;
    }
    {
      const std::lock_guard lock(stats_mutex_);
      stats_.stream = {};
    }
    fit_n_ = fit_sx_ = fit_sy_ = fit_sxx_ = fit_sxy_ = fit_syy_ = 0;
    envelope_ = 0;
    last_host_s_.reset();
    nominal_rate_ = 1 / real_per_sim;
    last_frame_id_.reset();
    consecutive_timeouts_ = 0;
    sink_ = &sink;
    GError* e = nullptr;
    flush_stream();
    arv_camera_start_acquisition(cam(camera_), &e);
    if (e != nullptr) {
      sink_ = nullptr;
      reply<Done>(std::move(done), error(FaultStatus::DeviceFault, "acquisition start refused: " + take(e)));
      return;
    }
    streaming_ = true;
    reply<Done>(std::move(done), Done{});
  });
}

void AravisCamera::stop_stream(Deadline, Completion<StreamStats> done) {
  post_to_camera([this, done = std::move(done)]() mutable {
    if ((streaming_ || averaging_) && camera_ != nullptr) arv_camera_stop_acquisition(cam(camera_), nullptr);
    // A spot grab the sequencer abandoned (an abort during reference points) ends
    // here too; left running until its deadline, it kept the camera "busy" for the
    // Reset and the resumed field after it.
    fail_average(error(FaultStatus::Cancelled, "averaging cancelled: the camera was stopped"));
    streaming_ = false;
    sink_ = nullptr;
    if (stream_ != nullptr) {
      guint64 completed = 0, failures = 0, underruns = 0;
      arv_stream_get_statistics(stm(stream_), &completed, &failures, &underruns);
      guint64 resent = 0, missing = 0;
      if (ARV_IS_GV_STREAM(stm(stream_))) arv_gv_stream_get_statistics(ARV_GV_STREAM(stm(stream_)), &resent, &missing);
      const std::lock_guard lock(stats_mutex_);
      stats_.completed = completed;
      stats_.failures = failures;
      stats_.underruns = underruns;
      stats_.stream.underruns = underruns;
      stats_.resent_packets = resent;
      stats_.missing_packets = missing;
    }
    reply<StreamStats>(std::move(done), statistics().stream);
  });
}

void AravisCamera::grab_average(int frames, Deadline deadline, Completion<AveragedFrame> done) {
  if (state() != LifecycleState::Active) {
    done(error(FaultStatus::InvalidState, std::string("grab in state ") + std::string(to_string(state()))));
    return;
  }
  const auto real_left = clock_.real_wait(deadline - clock_.now());
  post_to_camera([this, frames, real_left, done = std::move(done)]() mutable {
    if (camera_ == nullptr || streaming_ || averaging_) {
      reply<AveragedFrame>(std::move(done), error(FaultStatus::InvalidState, camera_ == nullptr ? "no camera" : "camera busy"));
      return;
    }
    average_sum_.clear();
    average_wanted_ = std::max(1, frames);
    average_got_ = 0;
    average_ = {};
    average_done_ = std::move(done);
    average_deadline_ = std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(real_left);
    last_frame_id_.reset();
    fit_n_ = fit_sx_ = fit_sy_ = fit_sxx_ = fit_sxy_ = fit_syy_ = 0;
    envelope_ = 0;
    last_host_s_.reset();
    // Spot frames come at a fixed real rate, whatever the last lock-in run left set:
    // the averaged frames of a reference point are then a few tens of ms.
    std::string why;
    set_frame_rate(kAverageFrameRateHz, why);
    if (!why.empty()) logging::get("camera")->warn("{}; averaging at the camera's current rate", why);
    GError* e = nullptr;
    flush_stream();
    arv_camera_start_acquisition(cam(camera_), &e);
    if (e != nullptr) {
      auto d = std::move(average_done_);
      reply<AveragedFrame>(std::move(d), error(FaultStatus::DeviceFault, "acquisition start refused: " + take(e)));
      return;
    }
    averaging_ = true;
  });
}

std::map<std::string, std::string> AravisCamera::recorded_features() const {
  const std::lock_guard lock(stats_mutex_);
  return recorded_;
}

std::shared_ptr<const LiveFrame> AravisCamera::live_frame() const {
  const std::lock_guard lock(stats_mutex_);
  return live_frame_;
}

CameraStatistics AravisCamera::statistics() const {
  const std::lock_guard lock(stats_mutex_);
  return stats_;
}

}  // namespace thermocell::drivers
