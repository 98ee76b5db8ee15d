#pragma once

#include <cstdint>
#include <string>

#include <boost/asio/ip/tcp.hpp>

// Where a device, a simulator or a server of the cell listens or is reached, and
// the one way every server of ours opens its port.
namespace thermocell {

struct Endpoint {
  std::string host;  // an IP address literal: a cell does not depend on DNS
  std::uint16_t port = 0;
  std::string to_string() const;
};

// Opens `acceptor` on the endpoint (an IP literal; port 0 lets the system pick),
// with SO_REUSEADDR so a restarted daemon or simulator gets its port back at once,
// and listens for one connection at a time. Returns the error; the caller names
// the endpoint in its message.
boost::system::error_code listen_on(boost::asio::ip::tcp::acceptor& acceptor, const Endpoint& endpoint);

}  // namespace thermocell
