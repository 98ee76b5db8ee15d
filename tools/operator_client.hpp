#pragma once

#include <boost/asio/local/stream_protocol.hpp>
#include <boost/asio/read_until.hpp>
#include <boost/asio/streambuf.hpp>
#include <boost/asio/write.hpp>

#include <istream>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

// A client of thermocelld's operator socket (controller/operator_socket.hpp): one
// JSON line out, one back. For thermocellctl and the soak bench.
namespace thermocell::tools {

class OperatorConnection {
 public:
  explicit OperatorConnection(const std::string& path) : socket_(io_) {
    try {
      socket_.connect(boost::asio::local::stream_protocol::endpoint(path));
    } catch (const boost::system::system_error& e) {
      throw std::runtime_error("cannot connect to thermocelld at " + path + ": " + e.code().message() +
                               " (is the daemon running? --socket or THERMOCELL_SOCKET name another socket)");
    }
  }
  nlohmann::json ask(const nlohmann::json& request) {
    boost::asio::write(socket_, boost::asio::buffer(request.dump() + "\n"));
    boost::asio::read_until(socket_, input_, '\n');
    std::istream in(&input_);
    std::string line;
    std::getline(in, line);
    return nlohmann::json::parse(line);
  }

 private:
  boost::asio::io_context io_;
  boost::asio::local::stream_protocol::socket socket_;
  boost::asio::streambuf input_;
};

}  // namespace thermocell::tools
