#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/local/stream_protocol.hpp>
#include <boost/asio/streambuf.hpp>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <list>
#include <optional>

#include <nlohmann/json.hpp>

#include "core/acceptor.hpp"

// The operator's Unix socket: one JSON object a line in, one a line out, for each
// client connected (thermocellctl). The socket file is mode 0660, so the cell's
// operator group may command the cell and nobody else.
namespace thermocell::controller {

// Lives on one event loop: call it from the loop's thread, and destroy it only
// after that loop has stopped.
class OperatorSocket {
 public:
  using Handler = std::function<nlohmann::json(const nlohmann::json&)>;
  // A request line longer than this is refused and its client dropped.
  static constexpr std::size_t kMaxLine = 64 * 1024;
  // thermocellctl connects once per command; a few at once (an operator, a script,
  // a monitoring probe), never unbounded: the next client is refused with a line.
  static constexpr std::size_t kMaxSessions = 16;
  // thermocellctl writes a request in one go: a line begun and not ended this long
  // is a stalled or hostile client. A client silent this long has been forgotten.
  static constexpr std::chrono::seconds kPartialLineTimeout{5};
  static constexpr std::chrono::seconds kIdleTimeout{600};

  // Removes a stale socket file (left by a crash), binds, chmods 0660 and starts
  // accepting. Throws Error naming the path when it cannot.
  OperatorSocket(boost::asio::io_context& io, std::filesystem::path path, Handler handler);
  ~OperatorSocket();
  const std::filesystem::path& path() const { return path_; }

  std::size_t clients() const { return sessions_.size(); }
  std::uint64_t refused_connections() const { return acceptor_.refused(); }

 private:
  struct Session {
    explicit Session(boost::asio::local::stream_protocol::socket s) : socket(std::move(s)), input(kMaxLine) {}
    boost::asio::local::stream_protocol::socket socket;
    boost::asio::streambuf input;
    std::string output;  // the reply being written; nothing is read meanwhile
    std::chrono::steady_clock::time_point last_bytes = std::chrono::steady_clock::now();
  };
  using SessionRef = std::list<Session>::iterator;

  void open_session(boost::asio::local::stream_protocol::socket socket, bool busy);
  void read(SessionRef session);
  void reply(SessionRef session, const nlohmann::json& answer, bool then_read);
  void close_session(SessionRef session);
  void sweep_sessions();

  boost::asio::io_context& io_;
  std::filesystem::path path_;
  Handler handler_;
  Acceptor<boost::asio::local::stream_protocol> acceptor_;
  std::list<Session> sessions_;
};

}  // namespace thermocell::controller
