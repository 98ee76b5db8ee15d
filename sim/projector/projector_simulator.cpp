#include "sim/projector/projector_simulator.hpp"

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/read_until.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/streambuf.hpp>
#include <boost/asio/write.hpp>

#include <charconv>
#include <cstdio>
#include <deque>
#include <sstream>

#include "core/acceptor.hpp"
#include "core/endpoint.hpp"
#include "core/error.hpp"
#include "core/logging.hpp"

namespace thermocell::sim {

namespace asio = boost::asio;
using tcp = asio::ip::tcp;

namespace {

// Numbers after the command word; false when one is missing or not a number.
bool numbers(std::istringstream& in, double* out, int count) {
  for (int i = 0; i < count; ++i) {
    std::string word;
    if (!(in >> word)) return false;
    const auto [end, ec] = std::from_chars(word.data(), word.data() + word.size(), out[i]);
    if (ec != std::errc() || end != word.data() + word.size()) return false;
  }
  std::string extra;
  return !(in >> extra);
}

}  // namespace

struct ProjectorSimulator::Impl {
  Impl(std::string h, std::uint16_t p, double residual, const Clock* c)
      : host(std::move(h)),
        port(p),
        clock(c),
        alignment_residual(residual),
        work(asio::make_work_guard(io)),
        acceptor(io, {"sim.projector", "projector simulator's listener", {}, 0}),
        input(kMaxLine) {}

  // The dialect's longest command (a polyline point) is some 60 bytes.
  static constexpr std::size_t kMaxLine = 4096;

  std::string host;
  std::uint16_t port;
  const Clock* clock;  // stamps when a mark is lit; null: marks count as steady
  std::atomic<double> alignment_residual;
  std::atomic<LinkFault> link_fault{LinkFault::None};
  asio::io_context io;
  asio::executor_work_guard<asio::io_context::executor_type> work;
  Acceptor<tcp> acceptor;
  std::unique_ptr<tcp::socket> client;
  asio::streambuf input;  // bounded: a longer line drops the client
  std::deque<std::string> output;
  std::uint64_t generation = 0;
  std::thread thread;

  mutable std::mutex mutex;  // what is lit and the status, read from other threads
  std::vector<LitMark> marks;
  std::vector<LitPolyline> polylines;
  std::vector<Eigen::Vector3d> polyline_building;
  int polyline_expected = -1;  // points still to come; -1 when not building
  ProjectorSimulatorStatus status;

  void accept() {
    acceptor.start({.peer =
                        [this](tcp::socket peer) {
                          drop();  // one client at a time
                          client = std::make_unique<tcp::socket>(std::move(peer));
                          input.consume(input.size());
                          {
                            const std::lock_guard lock(mutex);
                            ++status.connections;
                            status.client_connected = true;
                          }
                          read();
                        },
                    .sessions = nullptr,
                    .busy = nullptr});
  }

  void drop() {
    if (!client) return;
    ++generation;
    boost::system::error_code ignored;
    client->close(ignored);
    client.reset();
    output.clear();
    const std::lock_guard lock(mutex);
    status.client_connected = false;
    // Blank on disconnect: nobody is left to switch the laser off.
    marks.clear();
    polylines.clear();
    polyline_expected = -1;
    ++status.blanks;
  }

  void read() {
    const std::uint64_t g = generation;
    asio::async_read_until(*client, input, '\n', [this, g](boost::system::error_code ec, std::size_t n) {
      if (g != generation) return;
      if (ec) {
        drop();
        return;
      }
      std::string line(asio::buffers_begin(input.data()), asio::buffers_begin(input.data()) + static_cast<std::ptrdiff_t>(n));
      input.consume(n);
      while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.pop_back();
      if (link_fault == LinkFault::None) {
        reply(handle(line));
      } else if (link_fault == LinkFault::Garbage) {
        reply("\x7f#?%");
      }
      read();
    });
  }

  void reply(const std::string& text) {
    if (!client) return;
    output.push_back(text + "\r\n");
    if (output.size() == 1) write_next();
  }
  void write_next() {
    const std::uint64_t g = generation;
    asio::async_write(*client, asio::buffer(output.front()), [this, g](boost::system::error_code ec, std::size_t) {
      if (g != generation) return;
      if (ec) {
        drop();
        return;
      }
      output.pop_front();
      if (!output.empty()) write_next();
    });
  }

  std::string handle(const std::string& line) {
    {
      const std::lock_guard lock(mutex);
      ++status.commands;
    }
    std::istringstream in(line);
    std::string word;
    in >> word;
    double v[4] = {};
    const std::lock_guard lock(mutex);
    if (polyline_expected >= 0 && word != "PT" && word != "POLYEND") {
      polyline_expected = -1;
      polyline_building.clear();
      ++status.errors;
      return "ERR 4 polyline not finished";
    }
    if (word == "VERSION?") return "OK thermocell projector simulator 1";
    if (word == "ALIGN?") {
      char text[48];
      std::snprintf(text, sizeof(text), "OK ALIGN %.3f", alignment_residual.load());
      return text;
    }
    if (word == "STATUS?") return "OK STATUS LIT " + std::to_string(marks.size() + polylines.size());
    if (word == "BLANK") {
      marks.clear();
      polylines.clear();
      ++status.blanks;
      return "OK";
    }
    if (word == "CIRCLE" || word == "CROSS") {
      if (!numbers(in, v, 4) || v[3] <= 0) {
        ++status.errors;
        return "ERR 2 expected X Y Z SIZE";
      }
      marks.assign(1, LitMark{Eigen::Vector3d(v[0], v[1], v[2]), v[3], clock ? clock->now() : Clock::time_point{}});
      return "OK";
    }
    if (word == "POLY") {
      if (!numbers(in, v, 1) || v[0] < 2 || v[0] > 10000) {
        ++status.errors;
        return "ERR 2 expected a point count of 2-10000";
      }
      polyline_expected = static_cast<int>(v[0]);
      polyline_building.clear();
      return "OK";
    }
    if (word == "PT") {
      if (polyline_expected <= 0 || !numbers(in, v, 3)) {
        ++status.errors;
        return "ERR 2 PT outside a polyline or not X Y Z";
      }
      polyline_building.emplace_back(v[0], v[1], v[2]);
      --polyline_expected;
      return "OK";
    }
    if (word == "POLYEND") {
      const bool complete = polyline_expected == 0;
      polyline_expected = -1;
      if (!complete) {
        polyline_building.clear();
        ++status.errors;
        return "ERR 4 polyline point count does not match";
      }
      polylines.push_back({std::move(polyline_building), clock ? clock->now() : Clock::time_point{}});
      polyline_building.clear();
      return "OK";
    }
    ++status.errors;
    return "ERR 1 unknown command '" + word + "'";
  }
};

ProjectorSimulator::ProjectorSimulator(std::string host, std::uint16_t port, double alignment_residual_mm,
                                       const Clock* clock)
    : impl_(std::make_unique<Impl>(std::move(host), port, alignment_residual_mm, clock)) {}

ProjectorSimulator::~ProjectorSimulator() { stop(); }

void ProjectorSimulator::start() {
  Impl& s = *impl_;
  const boost::system::error_code ec = listen_on(s.acceptor.listener(), {s.host, s.port});
  if (ec) throw Error("projector simulator: cannot listen on " + s.host + ":" + std::to_string(s.port) + ": " + ec.message());
  port_ = s.acceptor.listener().local_endpoint().port();
  s.accept();
  s.thread = std::thread([&s] { s.io.run(); });
  logging::get("sim.projector")->info("projector simulator on {}:{}", s.host, port_);
}

void ProjectorSimulator::stop() {
  Impl& s = *impl_;
  if (!s.thread.joinable()) return;
  asio::post(s.io, [&s] {
    s.acceptor.close();
    s.drop();
  });
  s.work.reset();
  s.thread.join();
}

std::vector<LitMark> ProjectorSimulator::lit_marks() const {
  const std::lock_guard lock(impl_->mutex);
  return impl_->marks;
}

std::vector<LitPolyline> ProjectorSimulator::lit_polylines() const {
  const std::lock_guard lock(impl_->mutex);
  return impl_->polylines;
}

ProjectorSimulatorStatus ProjectorSimulator::status() const {
  const std::lock_guard lock(impl_->mutex);
  return impl_->status;
}

void ProjectorSimulator::set_alignment_residual(double mm) { impl_->alignment_residual = mm; }

void ProjectorSimulator::set_link_fault(LinkFault fault) { impl_->link_fault = fault; }

void ProjectorSimulator::drop_client() {
  asio::post(impl_->io, [this] { impl_->drop(); });
}

}  // namespace thermocell::sim
