// The one accept loop under every server, against plain loopback peers: the
// allow-list, the session cap with the server's last word, a failed accept tried
// again (out of descriptors), the sweep, and a listener closed and opened again.
#include <catch2/catch.hpp>

#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/read.hpp>
#include <boost/asio/write.hpp>

#include <chrono>
#include <list>

#include "core/acceptor.hpp"
#include "core/endpoint.hpp"
#include "tests/support/hostile_peer.hpp"
#include "tests/support/run_loop.hpp"

using namespace thermocell;
using test::run_until;
using namespace std::chrono_literals;
namespace asio = boost::asio;
using tcp = asio::ip::tcp;

namespace {

// A server that keeps what it accepts, as the PLC server keeps its sessions.
struct Server {
  explicit Server(asio::io_context& io, AcceptorSettings settings) : acceptor(io, std::move(settings)) {
    REQUIRE_FALSE(listen_on(acceptor.listener(), {"127.0.0.1", 0}, 16));
    port = acceptor.listener().local_endpoint().port();
    acceptor.start({.peer = [this](tcp::socket s) { sessions.push_back(std::move(s)); },
                    .sessions = [this] { return sessions.size(); },
                    .busy = [this](tcp::socket s) {
                      ++busy;
                      asio::write(s, asio::buffer(std::string("busy\n")));
                    }});
  }
  tcp::endpoint where() const { return {asio::ip::make_address("127.0.0.1"), port}; }

  Acceptor<tcp> acceptor;
  std::uint16_t port = 0;
  std::list<tcp::socket> sessions;
  int busy = 0;
};

tcp::socket connect_from(asio::io_context& io, const char* address, const tcp::endpoint& to) {
  tcp::socket s(io);
  s.open(tcp::v4());
  s.bind({asio::ip::make_address(address), 0});
  s.connect(to);
  return s;
}

}  // namespace

TEST_CASE("Acceptor: a peer off the allow-list is closed, a listed one is served", "[acceptor]") {
  asio::io_context io;
  Server server(io, {"test", "test listener", {"127.0.0.2"}, 0});
  tcp::socket stranger = connect_from(io, "127.0.0.1", server.where());
  REQUIRE(run_until(io, [&] { return server.acceptor.statistics().refused_peers == 1; }));
  CHECK(server.sessions.empty());
  // The stranger sees its connection closed.
  char byte = 0;
  boost::system::error_code ec;
  asio::read(stranger, asio::buffer(&byte, 1), ec);
  CHECK(ec == asio::error::eof);

  tcp::socket listed = connect_from(io, "127.0.0.2", server.where());
  REQUIRE(run_until(io, [&] { return server.sessions.size() == 1; }));
  CHECK(server.acceptor.statistics().accepted == 1);
}

TEST_CASE("Acceptor: an IPv4-mapped IPv6 peer is compared as its IPv4 address", "[acceptor]") {
  CHECK(address_allowed(asio::ip::make_address("::ffff:127.0.0.2"), {"127.0.0.2"}));
  CHECK_FALSE(address_allowed(asio::ip::make_address("::ffff:127.0.0.3"), {"127.0.0.2"}));
  CHECK_FALSE(address_allowed(asio::ip::make_address("127.0.0.2"), {"not-an-address"}));
}

TEST_CASE("Acceptor: over the cap the peer gets the server's last word, and a freed place is taken again", "[acceptor]") {
  asio::io_context io;
  Server server(io, {"test", "test listener", {}, 2});
  tcp::socket a = connect_from(io, "127.0.0.1", server.where());
  tcp::socket b = connect_from(io, "127.0.0.1", server.where());
  REQUIRE(run_until(io, [&] { return server.sessions.size() == 2; }));
  tcp::socket c = connect_from(io, "127.0.0.1", server.where());
  REQUIRE(run_until(io, [&] { return server.busy == 1; }));
  std::string line(5, '\0');
  asio::read(c, asio::buffer(line));
  CHECK(line == "busy\n");
  CHECK(server.acceptor.statistics().refused_busy == 1);
  CHECK(server.acceptor.refused() == 1);

  server.sessions.pop_front();
  tcp::socket d = connect_from(io, "127.0.0.1", server.where());
  REQUIRE(run_until(io, [&] { return server.sessions.size() == 2; }));
  CHECK(server.busy == 1);
}

TEST_CASE("Acceptor: an accept that fails for want of descriptors is tried again, and the peer is served", "[acceptor]") {
  asio::io_context io;
  Server server(io, {"test", "test listener", {}, 0, 20ms});
  test::DescriptorExhaustion exhaustion(1);  // one left: the client's socket takes it
  tcp::socket client = connect_from(io, "127.0.0.1", server.where());
  REQUIRE(run_until(io, [&] { return server.acceptor.statistics().accept_errors >= 1; }));
  CHECK(server.sessions.empty());
  exhaustion.release();
  REQUIRE(run_until(io, [&] { return server.sessions.size() == 1; }));
}

TEST_CASE("Acceptor: the sweep runs while listening and stops when closed", "[acceptor]") {
  asio::io_context io;
  Server server(io, {"test", "test listener", {}, 0});
  int sweeps = 0;
  server.acceptor.sweep_every(10ms, [&] { ++sweeps; });
  REQUIRE(run_until(io, [&] { return sweeps >= 3; }));
  server.acceptor.close();
  const int at_close = sweeps;
  io.restart();
  io.run_for(60ms);
  CHECK(sweeps == at_close);
}

TEST_CASE("Acceptor: closed and opened again, it accepts again", "[acceptor]") {
  asio::io_context io;
  Server server(io, {"test", "test listener", {}, 0});
  server.acceptor.close();
  // The aborted accept's completion runs after the listener is open again: it must
  // not leave the new listener without an accept outstanding.
  REQUIRE_FALSE(listen_on(server.acceptor.listener(), {"127.0.0.1", 0}));
  server.port = server.acceptor.listener().local_endpoint().port();
  server.acceptor.start({.peer = [&](tcp::socket s) { server.sessions.push_back(std::move(s)); }, .sessions = nullptr, .busy = nullptr});
  tcp::socket client = connect_from(io, "127.0.0.1", server.where());
  REQUIRE(run_until(io, [&] { return server.sessions.size() == 1; }));
}
