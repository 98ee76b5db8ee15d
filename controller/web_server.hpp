#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <thread>

#include <nlohmann/json.hpp>

#include "config/web.hpp"
#include "core/acceptor.hpp"
#include "core/endpoint.hpp"
#include "controller/web_board.hpp"

// The read-only web page of the cell (README "The live page"): HTTP and a
// WebSocket (Boost.Beast) on a thread and event loop of its own, serving
//   /                      the live page (web/index.html, app.js, style.css)
//   /three/...             three.js r111 from Debian's libjs-three
//   /api/status            the cell's status, as `thermocellctl status` prints it
//   /api/jobs              the job store's list
//   /api/live/model.json   the running job's model so far: sizes, layers, last field
//   /api/live/mesh.bin     its surface (ModelPreview::mesh)
//   /api/live/layer/N.rgb  layer N's colours, 3 bytes per vertex
//   /api/live/field/N.png  the last field's N-th image (amplitude and phase per frequency)
//   /api/live/frame.png    the camera's newest frame, colour-mapped
//   /jobs/ID/PATH          a file of a job's folder (report.json, model/model.glb, ...)
//   /ws                    a WebSocket: the status, pushed when it changes (4 times a second at most)
// Only GET and HEAD: nothing it serves changes the cell. A listener like the
// others, it bounds what a client may cost: request headers of 8 KiB, no body, a
// request complete within web.request_timeout_ms, a client idle between requests
// for as long, a download or push stalled for kWriteTimeout, and max_clients at
// once; paths are confined to what it serves.
namespace thermocell::controller {

class WebServer {
 public:
  static constexpr std::size_t kMaxHeaderBytes = 8 * 1024;
  static constexpr std::chrono::seconds kWriteTimeout{30};
  static constexpr std::chrono::milliseconds kPushInterval{250};

  // Binds and starts its thread; throws Error naming the address when it cannot.
  // `board` and the job folders are read from the server's thread.
  WebServer(const config::WebConfig& config, std::filesystem::path jobs_root, WebBoard& board);
  ~WebServer();
  WebServer(const WebServer&) = delete;
  WebServer& operator=(const WebServer&) = delete;

  std::uint16_t port() const { return port_; }
  const std::filesystem::path& assets() const { return site_.assets; }
  // Clients now, requests answered, clients refused (over max_clients) and cut
  // (timed out or over a limit), WebSockets opened: for the status.
  nlohmann::json statistics() const;

  // Changed on the server's thread only; atomic for statistics() on the loop.
  struct Counters {
    std::atomic<std::size_t> clients{0};
    std::atomic<std::uint64_t> requests{0};
    std::atomic<std::uint64_t> refused{0};
    std::atomic<std::uint64_t> cut{0};
    std::atomic<std::uint64_t> websockets{0};
  };
  // What every session reads; outlives them (io_ destroys the last ones).
  struct Site {
    config::WebConfig config;
    std::filesystem::path jobs_root;
    std::filesystem::path assets;
    WebBoard& board;
    Counters counters;
    // The server's thread only: the newest frame's PNG, encoded once for every
    // client (the camera copies a frame 5 times a second; clients may ask more often).
    std::shared_ptr<const drivers::LiveFrame> encoded_frame;
    std::string frame_png;
  };

 private:
  Site site_;
  boost::asio::io_context io_;
  Acceptor<boost::asio::ip::tcp> acceptor_;
  std::uint16_t port_ = 0;
  std::thread thread_;
};

// The page's files: `configured` when set, else share/thermocell/web beside the
// installed daemon, else the source tree's web/. Throws Error when none holds index.html.
std::filesystem::path find_web_assets(const std::filesystem::path& configured);

}  // namespace thermocell::controller
