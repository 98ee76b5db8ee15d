// The operator socket against clients no thermocellctl is: invalid UTF-8, alone or
// inside a JSON string, too many clients, a line trickled and never ended, and a
// process out of descriptors. Each gets a refusal or is dropped, and the socket
// answers the next request.
#include <catch2/catch.hpp>

#include <boost/asio/local/stream_protocol.hpp>
#include <boost/asio/read_until.hpp>
#include <boost/asio/streambuf.hpp>
#include <boost/asio/write.hpp>

#include <atomic>
#include <future>
#include <istream>
#include <thread>

#include <boost/asio/post.hpp>

#include <nlohmann/json.hpp>

#include "controller/operator_socket.hpp"
#include "tests/support/eventually.hpp"
#include "tests/support/hostile_peer.hpp"
#include "tests/support/temp_dir.hpp"

using namespace thermocell;
using nlohmann::json;
using stream = boost::asio::local::stream_protocol;

namespace {

// A socket serving `{"ok": true, "echo": request}` on its own loop thread.
class EchoServer {
 public:
  EchoServer()
      : server_(io_, dir_.path() / "ctl.sock",
                [this](const json& request) {
                  ++handled;
                  return json{{"ok", true}, {"echo", request}};
                }),
        loop_([this] { io_.run(); }) {}
  ~EchoServer() {
    io_.stop();
    loop_.join();
  }
  std::string path() const { return (dir_.path() / "ctl.sock").string(); }
  std::size_t clients() {
    std::size_t n = 0;
    post_and_wait([&] { n = server_.clients(); });
    return n;
  }
  std::atomic<int> handled{0};

 private:
  template <class F>
  void post_and_wait(F f) {
    std::promise<void> done;
    boost::asio::post(io_, [&] {
      f();
      done.set_value();
    });
    done.get_future().get();
  }
  test::TempDir dir_;
  boost::asio::io_context io_;
  controller::OperatorSocket server_;
  std::thread loop_;
};

// One request on a raw descriptor: the answer line, or "" when none came in time.
std::string ask_raw(int fd, const std::string& line) {
  ::send(fd, line.data(), line.size(), MSG_NOSIGNAL);
  std::string answer;
  char c = 0;
  while (::recv(fd, &c, 1, 0) == 1) {
    if (c == '\n') return answer;
    answer += c;
  }
  return "";
}

std::string exchange(stream::socket& s, boost::asio::streambuf& in, const std::string& bytes) {
  boost::asio::write(s, boost::asio::buffer(bytes));
  boost::asio::read_until(s, in, '\n');
  std::istream lines(&in);
  std::string line;
  std::getline(lines, line);
  return line;
}

}  // namespace

TEST_CASE("Operator socket: invalid UTF-8 is refused, and the next request is answered", "[operator]") {
  test::TempDir dir;
  boost::asio::io_context io;
  int handled = 0;
  controller::OperatorSocket server(io, dir.path() / "ctl.sock", [&](const json& request) {
    ++handled;
    return json{{"ok", true}, {"echo", request}};
  });
  std::thread loop([&] { io.run(); });
  {
    boost::asio::io_context client_io;
    stream::socket s(client_io);
    s.connect(stream::endpoint((dir.path() / "ctl.sock").string()));
    boost::asio::streambuf in;
    for (const std::string& bad : {std::string("\xff\n"), std::string("{\"command\": \"st\xc3\x28tus\"}\n")}) {
      const json answer = json::parse(exchange(s, in, bad), nullptr, false);
      REQUIRE_FALSE(answer.is_discarded());  // a valid JSON line, whatever came in
      CHECK(answer["ok"] == false);
    }
    CHECK(handled == 0);
    const json status = json::parse(exchange(s, in, "{\"command\": \"status\"}\n"));
    CHECK(status["ok"] == true);
    CHECK(handled == 1);
  }
  io.stop();
  loop.join();
}

TEST_CASE("Operator socket: a request ended by CRLF is answered like one ended by LF", "[operator]") {
  EchoServer server;
  const int fd = test::unix_connect(server.path());
  const json answer = json::parse(ask_raw(fd, "{\"command\": \"status\"}\r\n"));
  CHECK(answer["ok"] == true);
  CHECK(answer["echo"]["command"] == "status");
  ::close(fd);
}

TEST_CASE("Operator socket: clients beyond the cap are refused with a line, the open ones keep being served", "[operator]") {
  EchoServer server;
  std::vector<int> open;
  for (std::size_t i = 0; i < controller::OperatorSocket::kMaxSessions; ++i) open.push_back(test::unix_connect(server.path()));
  REQUIRE(test::eventually([&] { return server.clients() == controller::OperatorSocket::kMaxSessions; }));
  const int one_more = test::unix_connect(server.path());
  bool closed = false;
  const std::string refusal = test::read_until_closed(one_more, closed);
  CHECK(closed);
  CHECK_THAT(refusal, Catch::Contains("busy"));
  ::close(one_more);
  CHECK(json::parse(ask_raw(open.front(), "{\"command\": \"status\"}\n"))["ok"] == true);
  for (const int fd : open) ::close(fd);
  // Closed sessions free their places.
  CHECK(test::eventually([&] { return server.clients() == 0; }));
  const int later = test::unix_connect(server.path());
  CHECK(json::parse(ask_raw(later, "{\"command\": \"status\"}\n"))["ok"] == true);
  ::close(later);
}

TEST_CASE("Operator socket: a line trickled one byte every 400 ms stalls nobody and is dropped", "[operator]") {
  EchoServer server;
  const int slow = test::unix_connect(server.path(), 10000);
  std::atomic<bool> trickling{true};
  std::thread trickle([&] {
    const std::string never_ended = "{\"command\": \"status\", \"padding\": \"xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx";
    for (std::size_t i = 0; i < never_ended.size() && trickling; ++i) {
      if (::send(slow, never_ended.data() + i, 1, MSG_NOSIGNAL) != 1) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(400));
    }
  });
  // Meanwhile the others are answered.
  for (int i = 0; i < 5; ++i) {
    const int fd = test::unix_connect(server.path());
    INFO("request " << i << " while the slow client trickles");
    CHECK(json::parse(ask_raw(fd, "{\"command\": \"status\"}\n"))["ok"] == true);
    ::close(fd);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  // The unfinished line is dropped after kPartialLineTimeout, though bytes keep coming.
  bool closed = false;
  test::read_until_closed(slow, closed);
  CHECK(closed);
  trickling = false;
  trickle.join();
  ::close(slow);
  CHECK(server.handled == 5);
}

TEST_CASE("Operator socket: out of descriptors, the listener waits and serves once they are back", "[operator]") {
  EchoServer server;
  // No check runs while the descriptors are gone: a sanitizer's runtime needs one.
  test::DescriptorExhaustion exhaustion(1);  // one left: the client's own socket
  const std::size_t held = exhaustion.held();
  const int fd = test::unix_connect(server.path(), 500);
  // Queued in the backlog; the server cannot accept it, and does not spin or die.
  const std::string while_exhausted = ask_raw(fd, "{\"command\": \"status\"}\n");
  exhaustion.release();
  REQUIRE(held > 0);
  CHECK(while_exhausted.empty());
  const timeval wait{5, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &wait, sizeof(wait));
  std::string answer;
  char c = 0;
  while (::recv(fd, &c, 1, 0) == 1 && c != '\n') answer += c;
  CHECK(json::parse(answer, nullptr, false).value("ok", false) == true);
  ::close(fd);
}
