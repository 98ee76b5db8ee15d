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
// and listens with `backlog` connections waiting (one peer at a time for a device
// link; a deep backlog where a storm of connections must not crowd out the one
// client that matters). Returns the error; the caller names the endpoint in its
// message.
boost::system::error_code listen_on(boost::asio::ip::tcp::acceptor& acceptor, const Endpoint& endpoint, int backlog = 1);

}  // namespace thermocell
