#include "core/endpoint.hpp"

#include <boost/asio/ip/address.hpp>

namespace thermocell {

std::string Endpoint::to_string() const {
  // IPv6 literals need brackets before the port.
  const bool v6 = host.find(':') != std::string::npos;
  return (v6 ? "[" + host + "]" : host) + ":" + std::to_string(port);
}

boost::system::error_code listen_on(boost::asio::ip::tcp::acceptor& acceptor, const Endpoint& endpoint, int backlog) {
  boost::system::error_code ec;
  const auto address = boost::asio::ip::make_address(endpoint.host, ec);
  if (ec) return ec;
  const boost::asio::ip::tcp::endpoint where(address, endpoint.port);
  acceptor.open(where.protocol(), ec);
  if (!ec) acceptor.set_option(boost::asio::ip::tcp::acceptor::reuse_address(true), ec);
  if (!ec) acceptor.bind(where, ec);
  if (!ec) acceptor.listen(backlog, ec);
  return ec;
}

}  // namespace thermocell
