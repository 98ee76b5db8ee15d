// The TCP link under every TCP driver, against plain loopback peers made here:
// bytes both ways, a lost peer reported and reconnected with backoff, the bounded
// write queue, the reply deadline, the server role's peer-address check, and the
// request queue on top (order, one or several in flight, deadlines, fail-all).
#include <catch2/catch.hpp>

#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/read.hpp>
#include <boost/asio/write.hpp>

#include <chrono>
#include <optional>
#include <string>

#include "core/asio_clock.hpp"
#include "drivers/link/request_queue.hpp"
#include "drivers/link/tcp_link.hpp"
#include "tests/support/run_loop.hpp"

using namespace thermocell;
using test::run_for;
using test::run_until;
using namespace std::chrono_literals;
namespace asio = boost::asio;
using tcp = asio::ip::tcp;

namespace {

drivers::TcpLinkSettings client_of(std::uint16_t port) {
  drivers::TcpLinkSettings s;
  s.name = "lamps";
  s.source = FaultSource::Lamps;
  s.endpoint = {"127.0.0.1", port};
  s.connect_timeout = 500ms;
  s.backoff_initial = 20ms;
  s.backoff_max = 40ms;
  return s;
}

struct Peer {
  explicit Peer(asio::io_context& io) : acceptor(io, {asio::ip::make_address("127.0.0.1"), 0}) {}
  std::uint16_t port() const { return acceptor.local_endpoint().port(); }
  void accept() {
    acceptor.async_accept([this](const boost::system::error_code& ec, tcp::socket s) {
      if (!ec) socket.emplace(std::move(s));
    });
  }
  tcp::acceptor acceptor;
  std::optional<tcp::socket> socket;
};

struct Events {
  int ups = 0;
  int downs = 0;
  std::string data;
  std::string why;
  drivers::TcpLink::Handlers handlers() {
    return {[this] { ++ups; }, [this](std::string_view b) { data.append(b); },
            [this](const std::string& w) {
              ++downs;
              why = w;
            }};
  }
};

}  // namespace

TEST_CASE("TCP link: bytes both ways, a lost peer reported, and a new connection after the backoff", "[link]") {
  asio::io_context io;
  Peer peer(io);
  peer.accept();
  drivers::TcpLink link(io, client_of(peer.port()));
  Events events;
  link.set_handlers(events.handlers());
  std::optional<drivers::Result<>> first;
  link.open([&](drivers::Result<> r) { first = r; });
  REQUIRE(run_until(io, [&] { return first.has_value() && peer.socket.has_value(); }));
  REQUIRE(first->ok());
  CHECK(link.up());
  CHECK(events.ups == 0);  // the first connection is open's to report

  REQUIRE(link.send("hello").ok());
  std::string got(5, '\0');
  asio::read(*peer.socket, asio::buffer(got));
  CHECK(got == "hello");
  asio::write(*peer.socket, asio::buffer(std::string("answer")));
  REQUIRE(run_until(io, [&] { return events.data == "answer"; }));

  const std::uint64_t generation = link.generation();
  peer.accept();  // the next connection
  peer.socket->close();
  peer.socket.reset();
  REQUIRE(run_until(io, [&] { return events.downs == 1; }));
  CHECK_THAT(events.why, Catch::Contains("closed the connection"));
  CHECK(link.generation() > generation);
  CHECK_FALSE(link.send("lost").ok());
  REQUIRE(run_until(io, [&] { return events.ups == 1 && peer.socket.has_value(); }));
  CHECK(link.up());
  CHECK(link.statistics().connections == 2);
  CHECK(link.statistics().drops == 1);

  link.close();
  CHECK_FALSE(link.up());
  CHECK_FALSE(link.wanted());
}

TEST_CASE("TCP link: no peer is a clear first error, and the link connects once the peer is there", "[link]") {
  asio::io_context io;
  std::uint16_t port = 0;
  {
    Peer probe(io);
    port = probe.port();
  }  // closed: nothing listens on the port now
  drivers::TcpLink link(io, client_of(port));
  Events events;
  link.set_handlers(events.handlers());
  std::optional<drivers::Result<>> first;
  link.open([&](drivers::Result<> r) { first = r; });
  REQUIRE(run_until(io, [&] { return first.has_value(); }));
  REQUIRE_FALSE(first->ok());
  CHECK(first->error().source == FaultSource::Lamps);
  CHECK(first->error().status == FaultStatus::Disconnected);
  CHECK_THAT(first->error().detail, Catch::Contains("127.0.0.1:" + std::to_string(port)));

  tcp::acceptor late(io, {asio::ip::make_address("127.0.0.1"), port});
  std::optional<tcp::socket> accepted;
  late.async_accept([&](const boost::system::error_code& ec, tcp::socket s) {
    if (!ec) accepted.emplace(std::move(s));
  });
  REQUIRE(run_until(io, [&] { return events.ups == 1; }));
  CHECK(link.up());
}

TEST_CASE("TCP link: the write queue is bounded, and a full one refuses instead of growing", "[link]") {
  asio::io_context io;
  Peer peer(io);
  peer.accept();
  drivers::TcpLinkSettings s = client_of(peer.port());
  s.max_write_queue = 2;
  drivers::TcpLink link(io, s);
  std::optional<drivers::Result<>> first;
  link.open([&](drivers::Result<> r) { first = r; });
  REQUIRE(run_until(io, [&] { return first.has_value(); }));
  // Queued within one turn of the loop: nothing is written before the loop runs.
  CHECK(link.send("a").ok());
  CHECK(link.send("b").ok());
  const drivers::Result<> third = link.send("c");
  REQUIRE_FALSE(third.ok());
  CHECK(third.error().status == FaultStatus::Refused);
  CHECK(link.statistics().write_queue_full == 1);
}

TEST_CASE("TCP link: a reply deadline expires unless answered, and dies with its connection", "[link]") {
  asio::io_context io;
  Peer peer(io);
  peer.accept();
  drivers::TcpLink link(io, client_of(peer.port()));
  std::optional<drivers::Result<>> first;
  link.open([&](drivers::Result<> r) { first = r; });
  REQUIRE(run_until(io, [&] { return first.has_value() && peer.socket.has_value(); }));

  int expired = 0;
  link.await_reply(30ms, [&] { ++expired; });
  REQUIRE(run_until(io, [&] { return expired == 1; }));
  CHECK(link.statistics().reply_timeouts == 1);

  link.await_reply(30ms, [&] { ++expired; });
  link.answered();
  run_for(io, 100ms);  // well past the 30 ms
  CHECK(expired == 1);

  link.await_reply(30ms, [&] { ++expired; });
  link.drop("the driver's verdict");
  CHECK_FALSE(link.up());
  run_for(io, 100ms);
  CHECK(expired == 1);
  CHECK(link.statistics().drops == 1);
}

TEST_CASE("TCP link, server role: only the allowed address may connect", "[link]") {
  asio::io_context io;
  drivers::TcpLinkSettings s = client_of(0);
  s.name = "robot";
  s.source = FaultSource::Robot;
  s.server = true;
  s.allowed_peer = "127.0.0.2";
  drivers::TcpLink link(io, s);
  Events events;
  link.set_handlers(events.handlers());
  std::optional<drivers::Result<>> first;
  link.open([&](drivers::Result<> r) { first = r; });
  REQUIRE(run_until(io, [&] { return first.has_value(); }));
  REQUIRE(first->ok());  // listening
  REQUIRE(link.listen_port() != 0);
  const tcp::endpoint server(asio::ip::make_address("127.0.0.1"), link.listen_port());

  tcp::socket stranger(io);  // from 127.0.0.1
  stranger.connect(server);
  REQUIRE(run_until(io, [&] { return link.statistics().refused_peers == 1; }));
  CHECK_FALSE(link.up());
  CHECK(events.ups == 0);

  tcp::socket robot(io);
  robot.open(tcp::v4());
  robot.bind({asio::ip::make_address("127.0.0.2"), 0});
  robot.connect(server);
  REQUIRE(run_until(io, [&] { return events.ups == 1; }));
  CHECK(link.up());
}

TEST_CASE("TCP link settings refuse what cannot work, naming the member", "[link]") {
  drivers::TcpLinkSettings s = client_of(1);
  s.max_write_queue = 0;
  CHECK_THROWS_WITH(s.check(), Catch::Contains("max_write_queue"));
  s = client_of(1);
  s.allowed_peer = "robot.local";
  CHECK_THROWS_WITH(s.check(), Catch::Contains("allowed_peer"));
  s = client_of(1);
  s.backoff_max = 1ms;
  CHECK_THROWS_WITH(s.check(), Catch::Contains("backoff"));
}

// ---- the request queue on top of the link ----

namespace {

struct Ask {
  std::string text;
  std::vector<std::string>* log;
  void fail(const Fault& e) { log->push_back(text + " failed: " + e.detail); }
};

// A link connected to a peer, with a queue whose requests are "text\n" on the wire.
struct Queued {
  explicit Queued(drivers::RequestQueueSettings settings, const Clock& clock = steady)
      : peer(io), link(io, client_of(peer.port())),
        queue(io, clock, link, settings,
              {.send = [this](std::uint32_t id, Ask& a) { sent.push_back(id); return link.send(a.text + "\n"); },
               .expired = nullptr}) {
    peer.accept();
    link.set_handlers({nullptr, nullptr, [this](const std::string& why) {
                         queue.fail_all(link.fault(FaultStatus::Disconnected, "lost (" + why + ")"));
                       }});
    std::optional<drivers::Result<>> first;
    link.open([&](drivers::Result<> r) { first = r; });
    REQUIRE(run_until(io, [&] { return first.has_value() && peer.socket.has_value(); }));
    REQUIRE(first->ok());
  }
  std::string peer_read(std::size_t n) {
    REQUIRE(run_until(io, [&] { return peer.socket->available() >= n; }));  // the link writes from the loop
    std::string got(n, '\0');
    asio::read(*peer.socket, asio::buffer(got));
    return got;
  }
  Clock::time_point in(std::chrono::milliseconds d) const { return steady.now() + d; }

  inline static SteadyClock steady;
  asio::io_context io;
  Peer peer;
  drivers::TcpLink link;
  drivers::RequestQueue<Ask> queue;
  std::vector<std::uint32_t> sent;
  std::vector<std::string> log;
};

}  // namespace

TEST_CASE("Request queue: one in flight, in order, and the next goes out when the first is answered", "[link][queue]") {
  Queued q({1, 1000ms});
  const auto a = q.queue.push({"a", &q.log}, q.in(5s));
  const auto b = q.queue.push({"b", &q.log}, q.in(5s));
  CHECK(q.sent == std::vector<std::uint32_t>{a});
  CHECK(q.peer_read(2) == "a\n");
  CHECK(q.queue.oldest() == a);
  CHECK(q.queue.in_flight(b) == nullptr);  // waiting, not in flight
  CHECK_FALSE(q.queue.answer(b, [](Ask&) {}));
  REQUIRE(q.queue.answer(a, [&](Ask& r) { q.log.push_back(r.text + " answered"); }));
  CHECK(q.sent == std::vector<std::uint32_t>{a, b});
  CHECK(q.peer_read(2) == "b\n");
  CHECK(q.log == std::vector<std::string>{"a answered"});
}

TEST_CASE("Request queue: a deadline passed before sending fails unsent, and no answer in time fails it and sends the next", "[link][queue]") {
  Queued q({1, 50ms});
  q.queue.push({"late", &q.log}, q.in(-1ms));
  CHECK(q.sent.empty());
  REQUIRE(q.log.size() == 1);
  CHECK(q.log[0] == std::string("late failed: ") + drivers::kDeadlinePassedUnsent);

  q.queue.push({"silent", &q.log}, q.in(5s));
  q.queue.push({"next", &q.log}, q.in(5s));
  REQUIRE(run_until(q.io, [&] { return q.log.size() == 2; }));
  CHECK_THAT(q.log[1], Catch::StartsWith("silent failed: no answer from") && Catch::Contains("within 50 ms"));
  CHECK(q.sent.size() == 2);  // "next" went out after the time-out
  CHECK(q.link.statistics().reply_timeouts == 1);
}

TEST_CASE("Request queue: a lost link fails every request, queued and in flight", "[link][queue]") {
  Queued q({1, 1000ms});
  q.queue.push({"a", &q.log}, q.in(5s));
  q.queue.push({"b", &q.log}, q.in(5s));
  q.peer.socket->close();
  REQUIRE(run_until(q.io, [&] { return q.log.size() == 2; }));
  CHECK_THAT(q.log[0], Catch::StartsWith("a failed: lost"));
  CHECK_THAT(q.log[1], Catch::StartsWith("b failed: lost"));
  CHECK(q.queue.idle());
  q.queue.push({"c", &q.log}, q.in(5s));  // no link: fails at once, unsent
  REQUIRE(q.log.size() == 3);
  CHECK_THAT(q.log[2], Catch::StartsWith("c failed: no link to"));
}

TEST_CASE("Request queue: several in flight, each ended by its own deadline on the injected clock", "[link][queue]") {
  ManualClock manual;
  const ClockBinding binding(manual);
  Queued q({2, 0ms}, manual);
  const auto a = q.queue.push({"a", &q.log}, manual.now() + 1s);
  const auto b = q.queue.push({"b", &q.log}, manual.now() + 3s);
  q.queue.push({"c", &q.log}, manual.now() + 10s);
  CHECK(q.sent == std::vector<std::uint32_t>{a, b});  // two at most
  CHECK(q.queue.count_in_flight([](const Ask&) { return true; }) == 2);
  manual.advance(2s);
  REQUIRE(run_until(q.io, [&] { return q.log.size() == 1; }));
  CHECK_THAT(q.log[0], Catch::StartsWith("a failed: no answer before the request's deadline"));
  CHECK(q.sent.size() == 3);  // "c" took a's place
  CHECK(q.queue.in_flight(b) != nullptr);
  // fail_all with a selection ends only those selected.
  q.queue.fail_all(q.link.fault(FaultStatus::Cancelled, "cancelled"), [](const Ask& r) { return r.text == "b"; });
  REQUIRE(q.log.size() == 2);
  CHECK(q.log[1] == "b failed: cancelled");
  CHECK(q.queue.count_in_flight([](const Ask&) { return true; }) == 1);
}
