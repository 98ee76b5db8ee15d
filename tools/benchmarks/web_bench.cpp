// The live page's server under load: keep-alive clients on loopback asking for the
// status and the camera's frame as fast as they are answered, and meanwhile the
// cell's side posting its status 4 times a second as the daemon's loop does. The
// figures: requests answered per second and their latency, and how long the cell's
// post took (it must stay a pointer swap, whatever the clients do).
#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>

#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>
#include <vector>

#include "controller/web_server.hpp"
#include "tools/benchmarks/bench_output.hpp"

namespace thermocell::bench {
namespace {
namespace http = boost::beast::http;
using tcp = boost::asio::ip::tcp;
using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

}  // namespace

int run_web_bench(int trials) {
  controller::WebBoard board;
  // A status the size of the demo cell's (about 3 KiB), and a 640 x 512 frame.
  const std::string status = R"({"state":"Execute","filler":")" + std::string(3000, 'x') + "\"}";
  board.status.set(std::make_shared<const std::string>(status));
  auto frame = std::make_shared<drivers::LiveFrame>();
  frame->width = 640;
  frame->height = 512;
  for (std::uint32_t i = 0; i < 640 * 512; ++i) frame->pixels.push_back(static_cast<std::uint16_t>(20000 + (i * 7919u) % 3000));
  // A new copy every 200 ms, as the camera driver makes them.
  std::mutex frame_mutex;
  std::shared_ptr<const drivers::LiveFrame> current = frame;
  auto copied = Clock::now();
  board.live_frame = [&] {
    const std::lock_guard lock(frame_mutex);
    if (Clock::now() - copied > std::chrono::milliseconds(200)) {
      current = std::make_shared<const drivers::LiveFrame>(*frame);
      copied = Clock::now();
    }
    return current;
  };
  config::WebConfig config;
  config.port = 0;
  config.assets = std::string(THERMOCELL_SOURCE_DIR) + "/web";
  controller::WebServer server(config, std::string(THERMOCELL_SOURCE_DIR) + "/var", board);

  const auto seconds = std::chrono::seconds(std::clamp(trials / 100, 2, 30));  // --trials 500: 5 s
  for (const char* target : {"/api/status", "/api/live/frame.png"}) {
    for (const int clients : {1, 8}) {
      std::atomic<bool> stop{false};
      std::mutex mutex;
      std::vector<double> latency_ms;
      std::vector<std::thread> threads;
      const auto start = Clock::now();
      for (int c = 0; c < clients; ++c) {
        threads.emplace_back([&] {
          boost::asio::io_context io;
          tcp::socket socket(io);
          socket.connect({boost::asio::ip::make_address("127.0.0.1"), server.port()});
          boost::beast::flat_buffer buffer;
          std::vector<double> mine;
          while (!stop) {
            http::request<http::empty_body> request(http::verb::get, target, 11);
            request.set(http::field::host, "127.0.0.1");
            const auto sent = Clock::now();
            http::write(socket, request);
            http::response<http::string_body> response;
            http::read(socket, buffer, response);
            if (response.result() != http::status::ok) break;
            mine.push_back(ms_since(sent));
          }
          const std::lock_guard lock(mutex);
          latency_ms.insert(latency_ms.end(), mine.begin(), mine.end());
        });
      }
      // The cell's side meanwhile: a post every 250 ms.
      std::vector<double> post_us;
      while (Clock::now() - start < seconds) {
        const auto t = Clock::now();
        board.status.set(std::make_shared<const std::string>(status));
        post_us.push_back(ms_since(t) * 1000);
        std::this_thread::sleep_for(std::chrono::milliseconds(250));
      }
      stop = true;
      for (auto& t : threads) t.join();
      const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
      const std::string c = std::string("GET ") + target + ", " + std::to_string(clients) + " keep-alive client" +
                            (clients == 1 ? "" : "s") + " on loopback";
      emit("web", c, "requests_per_s", static_cast<double>(latency_ms.size()) / elapsed, "1/s");
      emit("web", c, "latency_ms_p50", percentile(latency_ms, 50), "ms");
      emit("web", c, "latency_ms_p99", percentile(latency_ms, 99), "ms");
      emit("web", c, "cell_status_post_us_max", post_us.empty() ? NAN : *std::max_element(post_us.begin(), post_us.end()), "us");
    }
  }
  return 0;
}

}  // namespace thermocell::bench
