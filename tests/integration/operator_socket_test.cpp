// The operator socket against bytes no thermocellctl sends: invalid UTF-8, alone or
// inside a JSON string. Each gets a refusal, and the socket answers the next request.
#include <catch2/catch.hpp>

#include <boost/asio/local/stream_protocol.hpp>
#include <boost/asio/read_until.hpp>
#include <boost/asio/streambuf.hpp>
#include <boost/asio/write.hpp>

#include <istream>
#include <thread>

#include <nlohmann/json.hpp>

#include "controller/operator_socket.hpp"
#include "tests/support/temp_dir.hpp"

using namespace thermocell;
using nlohmann::json;
using stream = boost::asio::local::stream_protocol;

namespace {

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
