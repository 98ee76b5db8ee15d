#pragma once

#include <boost/asio/io_context.hpp>

#include <atomic>
#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "core/backoff.hpp"
#include "core/logging.hpp"
#include "config/cell.hpp"
#include "drivers/camera.hpp"

// The IR camera through Aravis 0.8 (GigE Vision). One thread, the camera thread,
// owns every call into Aravis: commands from the event loop are queued to it, and
// while streaming it pops the buffers and hands each frame to the FrameSink
// straight from Aravis' buffer (no copy), then gives the buffer back.
//
// Known limitation on Debian 12 (Aravis 0.8.26): cameras of FLIR's A6750 family
// need Aravis 0.8.36 or later; with older versions they do not stream.
namespace thermocell::drivers {

struct CameraStatistics {
  StreamStats stream;             // of the current or last stream
  std::uint64_t completed = 0;    // Aravis' own counters
  std::uint64_t failures = 0;
  std::uint64_t underruns = 0;
  std::uint64_t resent_packets = 0;
  std::uint64_t missing_packets = 0;
  std::uint64_t reconnects = 0;
  unsigned packet_size = 0;
  int socket_buffer_bytes = 0;
  // Camera clock to daemon clock: host = offset + rate * device (see on_buffer).
  double clock_rate = 1;
  double clock_offset_s = 0;
  double clock_residual_rms_s = 0;
};

// Lives on one event loop: call it from the loop's thread and destroy it only after
// the loop has stopped.
class AravisCamera final : public Camera {
 public:
  // Real frame rate of grab_average (a cooled MWIR camera's full-frame rate is 100-200 Hz).
  static constexpr double kAverageFrameRateHz = 100;
  AravisCamera(boost::asio::io_context& io, config::CameraConfig config, int width, int height, const Clock& clock);
  ~AravisCamera() override;

  std::string_view name() const override { return "camera"; }

  // `request.frame_rate_hz` is on the injected clock; the camera runs in real time.
  void start_stream(const StreamRequest& request, FrameSink& sink, Deadline deadline, Completion<> done) override;
  void stop_stream(Deadline deadline, Completion<StreamStats> done) override;
  void grab_average(int frames, Deadline deadline, Completion<AveragedFrame> done) override;

  // The features as read back after configure, for every dataset.
  std::map<std::string, std::string> recorded_features() const;
  CameraStatistics statistics() const;
  // The newest frame copied for the live page, from any thread; null before the first.
  std::shared_ptr<const LiveFrame> live_frame() const;

 protected:
  // Opens the camera (by IP address, or by serial / Aravis id with discovery),
  // sets Mono16, the region, the packet size, the socket buffer and the configured
  // features, and reads them back for the record.
  void on_configure(Deadline deadline, Completion<> done) override;
  // Stops the stream; also its safe state.
  void on_deactivate(Deadline deadline, Completion<> done) override;

 private:
  void post_to_camera(std::function<void()> task);
  template <class T>
  void reply(Completion<T> done, Result<T> result);
  void camera_thread();
  bool open(std::string& error);       // camera thread
  void* connect(std::string& why, int& mtu);  // camera thread: an ArvCamera, or nullptr
  bool set_packet_size(int mtu, unsigned& packet, std::string& why);  // camera thread
  void record_setup(unsigned packet);  // camera thread
  void close();                        // camera thread
  void pump_stream();
  void flush_stream();                  // camera thread, while streaming
  void fail_average(const Fault& e);  // camera thread: ends the grab in progress, if any, with e
  void on_buffer(void* buffer);        // camera thread
  void lost_camera(const std::string& why);  // camera thread
  void set_frame_rate(double real_hz, std::string& error);
  void fit_clock(double device_s, double host_s);
  Clock::time_point device_to_host_time(std::uint64_t device_ns, double host_s);  // camera thread
  void add_to_average(const std::uint16_t* pixels, int width, int height, Clock::time_point host_time);  // camera thread
  Fault error(FaultStatus status, std::string detail) const { return {FaultSource::Camera, status, std::move(detail)}; }

  boost::asio::io_context& io_;
  config::CameraConfig config_;
  int width_ = 0;
  int height_ = 0;
  const Clock& clock_;

  std::thread thread_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<std::function<void()>> tasks_;
  bool quit_ = false;

  // Camera thread only.
  void* camera_ = nullptr;  // ArvCamera
  void* stream_ = nullptr;  // ArvStream
  unsigned long control_lost_handler_ = 0;
  std::atomic<bool> control_lost_{false};
  FrameSink* sink_ = nullptr;
  bool streaming_ = false;
  bool averaging_ = false;
  int consecutive_timeouts_ = 0;
  std::optional<std::uint64_t> last_frame_id_;
  std::uint64_t unwrapped_id_ = 0;  // last_frame_id_ counted on past the wrap
  std::vector<double> average_sum_;
  int average_wanted_ = 0;
  int average_got_ = 0;
  AveragedFrame average_;
  std::function<void(Result<AveragedFrame>)> average_done_;
  std::chrono::steady_clock::time_point average_deadline_;
  Backoff reconnect_backoff_{std::chrono::milliseconds(200), std::chrono::milliseconds(5000)};
  std::chrono::steady_clock::time_point next_reconnect_;
  bool reconnecting_ = false;
  // Clock fit: sums over the stream of (device, host) in seconds, relative to the first.
  double fit_device0_ = 0, fit_host0_ = 0;
  double fit_n_ = 0, fit_sx_ = 0, fit_sy_ = 0, fit_sxx_ = 0, fit_sxy_ = 0, fit_syy_ = 0;
  double envelope_ = 0;            // lower envelope of host - rate * device (relative to the first frame)
  double nominal_rate_ = 1;        // daemon-clock seconds per camera second (a simulated clock's scale)
  std::optional<double> last_host_s_;

  mutable std::mutex stats_mutex_;
  logging::Throttle malformed_log_;  // on_buffer only
  CameraStatistics stats_;
  std::shared_ptr<const LiveFrame> live_frame_;  // under stats_mutex_
  std::chrono::steady_clock::time_point live_copied_;  // camera thread
  std::map<std::string, std::string> recorded_;
};

}  // namespace thermocell::drivers
