#pragma once

#include <boost/asio/ip/tcp.hpp>

#include "config/cell.hpp"

namespace thermocell {

// Opens `acceptor` on the endpoint (an IP literal; port 0 lets the system pick),
// with SO_REUSEADDR so a restarted daemon or simulator gets its port back at once,
// and listens for one connection at a time. Returns the error; the caller names
// the endpoint in its message.
boost::system::error_code listen_on(boost::asio::ip::tcp::acceptor& acceptor, const config::Endpoint& endpoint);

}  // namespace thermocell
