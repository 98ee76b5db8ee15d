#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/local/stream_protocol.hpp>

#include <filesystem>
#include <functional>

#include <nlohmann/json.hpp>

// The operator's Unix socket: one JSON object a line in, one a line out, for each
// client connected (thermocellctl). The socket file is mode 0660, so the cell's
// operator group may command the cell and nobody else.
namespace thermocell::controller {

class OperatorSocket {
 public:
  using Handler = std::function<nlohmann::json(const nlohmann::json&)>;
  // A request line longer than this is refused and its client dropped.
  static constexpr std::size_t kMaxLine = 64 * 1024;

  // Removes a stale socket file (left by a crash), binds, chmods 0660 and starts
  // accepting. Throws Error naming the path when it cannot.
  OperatorSocket(boost::asio::io_context& io, std::filesystem::path path, Handler handler);
  ~OperatorSocket();
  const std::filesystem::path& path() const { return path_; }

 private:
  void accept();

  boost::asio::io_context& io_;
  std::filesystem::path path_;
  Handler handler_;
  boost::asio::local::stream_protocol::acceptor acceptor_;
};

}  // namespace thermocell::controller
