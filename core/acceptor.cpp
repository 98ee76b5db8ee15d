#include "core/acceptor.hpp"

namespace thermocell {

bool address_allowed(const boost::asio::ip::address& peer, const std::vector<std::string>& allowed) {
  boost::asio::ip::address a = peer;
  if (a.is_v6() && a.to_v6().is_v4_mapped()) a = boost::asio::ip::make_address_v4(boost::asio::ip::v4_mapped, a.to_v6());
  for (const std::string& entry : allowed) {
    boost::system::error_code ec;
    const boost::asio::ip::address listed = boost::asio::ip::make_address(entry, ec);
    if (!ec && listed == a) return true;
  }
  return false;
}

}  // namespace thermocell
