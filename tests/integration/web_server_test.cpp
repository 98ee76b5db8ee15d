// The web server as a client sees it, over loopback: what it serves, what it
// refuses, and that no client can stall it or take more than its share.
#include "controller/web_server.hpp"

#include <boost/asio/connect.hpp>
#include <boost/asio/read.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include <opencv2/imgcodecs.hpp>

#include <catch2/catch.hpp>

#include <chrono>
#include <fstream>
#include <thread>

#include "core/error.hpp"
#include "reconstruction/model/image_png.hpp"
#include "tests/support/eventually.hpp"
#include "tests/support/temp_dir.hpp"

namespace {
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;
using thermocell::controller::ModelPreview;
using thermocell::controller::WebBoard;
using thermocell::controller::WebServer;
using namespace std::chrono_literals;

struct Reply {
  unsigned status = 0;
  std::string body;
  std::string content_type;
  std::string content_length;
};

// One raw request on a fresh connection; the whole reply, read until the server
// closes or its Content-Length is complete.
Reply raw(std::uint16_t port, const std::string& request) {
  asio::io_context io;
  tcp::socket socket(io);
  socket.connect({asio::ip::make_address("127.0.0.1"), port});
  asio::write(socket, asio::buffer(request));
  beast::flat_buffer buffer;
  http::response_parser<http::string_body> parser;
  parser.body_limit(64 * 1024 * 1024);
  parser.skip(request.rfind("HEAD ", 0) == 0);
  beast::error_code ec;
  http::read(socket, buffer, parser, ec);
  if (ec) throw std::runtime_error("no reply: " + ec.message());
  const auto& response = parser.get();
  return {response.result_int(), response.body(), std::string(response[http::field::content_type]),
          std::string(response[http::field::content_length])};
}

Reply get(std::uint16_t port, const std::string& target) {
  return raw(port, "GET " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n");
}

std::string file_text(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

struct Site {
  thermocell::test::TempDir dir;
  WebBoard board;
  thermocell::config::WebConfig config;
  Site() {
    dir.write("web/index.html", "<!doctype html><title>the page</title>");
    dir.write("web/app.js", "console.log('app');");
    dir.write("jobs/20261218T000000Z-plate/report.json", "{\"defects\": []}");
    dir.write("jobs/20261218T000000Z-plate/model/model.glb", std::string(100'000, 'g'));
    dir.write("jobs/20261218T000000Z-plate/.hidden", "x");
    dir.write("secret.txt", "not to be served");
    std::filesystem::create_symlink(dir.path() / "secret.txt", dir.path() / "jobs/20261218T000000Z-plate/link.txt");
    config.address = "127.0.0.1";
    config.port = 0;
    config.assets = dir.path() / "web";
    config.max_clients = 4;
    config.request_timeout_ms = 400;
  }
  std::filesystem::path jobs() const { return dir.path() / "jobs"; }
};

}  // namespace

TEST_CASE("The web server serves the page, the status, the live model and job files", "[web]") {
  Site site;
  site.board.status.set(std::make_shared<const std::string>(R"({"state":"Idle"})"));
  site.board.jobs.set(std::make_shared<const std::string>(R"({"ok":true,"jobs":[]})"));
  WebServer server(site.config, site.jobs(), site.board);
  const auto port = server.port();

  const Reply page = get(port, "/");
  CHECK(page.status == 200);
  CHECK(page.content_type.find("text/html") == 0);
  CHECK(page.body == file_text(site.config.assets / "index.html"));
  CHECK(get(port, "/app.js").body == "console.log('app');");

  CHECK(get(port, "/api/status").body == R"({"state":"Idle"})");
  site.board.status.set(std::make_shared<const std::string>(R"({"state":"Execute"})"));
  CHECK(get(port, "/api/status").body == R"({"state":"Execute"})");
  CHECK(get(port, "/api/jobs").content_type == "application/json");

  const Reply model = get(port, "/jobs/20261218T000000Z-plate/model/model.glb");
  CHECK(model.status == 200);
  CHECK(model.content_type == "model/gltf-binary");
  CHECK(model.body.size() == 100'000);
  const Reply head = raw(port, "HEAD /jobs/20261218T000000Z-plate/model/model.glb HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
  CHECK(head.status == 200);
  CHECK(head.content_length == "100000");
  CHECK(head.body.empty());

  SECTION("three.js comes from Debian's libjs-three") {
    const auto three = site.config.three_js / "three.min.js";
    REQUIRE(std::filesystem::exists(three));
    const Reply js = get(port, "/three/three.min.js");
    CHECK(js.status == 200);
    CHECK(js.body.size() == std::filesystem::file_size(three));
    CHECK(get(port, "/three/../../../etc/passwd").status != 200);
  }

  SECTION("no live model before the first field; then its mesh, colours and images") {
    CHECK(get(port, "/api/live/model.json").status == 404);
    CHECK(get(port, "/api/live/frame.png").status == 404);
    auto preview = std::make_shared<ModelPreview>();
    preview->job = "20261218T000000Z-plate";
    preview->fields = 2;
    preview->vertices = 3;
    preview->triangles = 1;
    preview->mesh = std::make_shared<const std::string>(std::string(3 * 12 + 12, '\1'));
    preview->layers.push_back({0.4, 0.56, 1.5, std::string(9, '\x80')});
    cv::Mat image(4, 6, CV_32FC1, cv::Scalar(1.0f));
    preview->field_images.emplace_back("amplitude 0.4 Hz",
                                       thermocell::color_png(image, thermocell::percentile_colors(image)));
    site.board.preview.set(preview);
    const auto info = nlohmann::json::parse(get(port, "/api/live/model.json").body);
    CHECK(info["fields"] == 2);
    CHECK(info["layers"][0]["depth_mm"] == 0.56);
    CHECK(info["field_images"][0] == "amplitude 0.4 Hz");
    CHECK(get(port, "/api/live/mesh.bin").body.size() == 48);
    CHECK(get(port, "/api/live/layer/0.rgb").body == std::string(9, '\x80'));
    CHECK(get(port, "/api/live/layer/1.rgb").status == 404);
    const std::string png = get(port, "/api/live/field/0.png").body;
    const cv::Mat decoded = cv::imdecode(std::vector<unsigned char>(png.begin(), png.end()), cv::IMREAD_COLOR);
    CHECK(decoded.cols == 6);
    CHECK(decoded.rows == 4);
  }

  SECTION("the camera's frame, colour-mapped") {
    site.board.live_frame = [] {
      auto f = std::make_shared<thermocell::drivers::LiveFrame>();
      f->width = 8;
      f->height = 5;
      for (int i = 0; i < 40; ++i) f->pixels.push_back(static_cast<std::uint16_t>(1000 + 50 * i));
      return std::shared_ptr<const thermocell::drivers::LiveFrame>(f);
    };
    const Reply frame = get(port, "/api/live/frame.png");
    CHECK(frame.content_type == "image/png");
    const cv::Mat decoded = cv::imdecode(std::vector<unsigned char>(frame.body.begin(), frame.body.end()), cv::IMREAD_COLOR);
    CHECK(decoded.cols == 8);
    CHECK(decoded.rows == 5);
  }
}

TEST_CASE("The web server refuses what it does not serve, and stays up", "[web]") {
  Site site;
  WebServer server(site.config, site.jobs(), site.board);
  const auto port = server.port();
  // Outside what it serves: none may answer 200, whatever the spelling.
  for (const char* target : {"/../secret.txt", "/jobs/../secret.txt", "/jobs/%2e%2e/secret.txt", "/jobs/..%2fsecret.txt",
                             "/jobs/20261218T000000Z-plate/.hidden", "/jobs/20261218T000000Z-plate/link.txt",
                             "/jobs/20261218T000000Z-plate/%00report.json", "/jobs\\..\\secret.txt", "/%ff%fe",
                             "/jobs/20261218T000000Z-plate/", "/nothing", "relative", "/three/three.min.js/../x.css"}) {
    INFO(target);
    const Reply reply = get(port, target);
    CHECK(reply.status >= 400);
    CHECK(reply.body.find("not to be served") == std::string::npos);
  }
  CHECK(get(port, "/api/status").status == 503);  // the daemon has posted no status yet

  // Read-only: nothing it serves takes a command.
  const Reply post = raw(port, "POST /api/status HTTP/1.1\r\nHost: x\r\nContent-Length: 0\r\nConnection: close\r\n\r\n");
  CHECK(post.status == 405);
  const Reply body = raw(port, "GET / HTTP/1.1\r\nHost: x\r\nContent-Length: 5\r\nConnection: close\r\n\r\nabcde");
  CHECK(body.status == 413);
  const Reply big = raw(port, "GET / HTTP/1.1\r\nHost: x\r\nX-Filler: " + std::string(9000, 'a') + "\r\n\r\n");
  CHECK(big.status == 431);
  const Reply garbage = raw(port, "\x01\x02 not http at all\r\n\r\n");
  CHECK(garbage.status == 400);
  const Reply utf8 = raw(port, "GET /\xff\xfe\xc0 HTTP/1.1\r\nHost: \xff\r\nConnection: close\r\n\r\n");
  CHECK(utf8.status >= 400);

  // Afterwards it still serves, and it counted what it cut.
  CHECK(get(port, "/").status == 200);
  CHECK(server.statistics()["cut"].get<int>() >= 3);
}

TEST_CASE("A slow or idle client is cut after the request timeout and holds up no one meanwhile", "[web]") {
  Site site;
  WebServer server(site.config, site.jobs(), site.board);
  const auto port = server.port();
  asio::io_context io;
  tcp::socket slow(io);
  slow.connect({asio::ip::make_address("127.0.0.1"), port});
  asio::write(slow, asio::buffer(std::string("GET / HTTP/1.1\r\nHost: 127.")));  // and no more
  tcp::socket idle(io);
  idle.connect({asio::ip::make_address("127.0.0.1"), port});

  // Served at once while the two hold their connections.
  const auto start = std::chrono::steady_clock::now();
  CHECK(get(port, "/").status == 200);
  CHECK(std::chrono::steady_clock::now() - start < 300ms);

  // Both closed by the server after 400 ms: a read ends.
  for (tcp::socket* s : {&slow, &idle}) {
    char c;
    beast::error_code ec;
    s->read_some(asio::buffer(&c, 1), ec);
    CHECK(ec);
  }
  CHECK(thermocell::test::eventually([&] { return server.statistics()["clients"] == 0; }, 2000ms));
  CHECK(server.statistics()["cut"].get<int>() >= 2);
}

TEST_CASE("Clients beyond max_clients are answered 503, and their slots come back", "[web]") {
  Site site;
  site.config.request_timeout_ms = 5000;
  WebServer server(site.config, site.jobs(), site.board);
  const auto port = server.port();
  asio::io_context io;
  std::vector<tcp::socket> held;
  for (int i = 0; i < site.config.max_clients; ++i) {
    held.emplace_back(io);
    held.back().connect({asio::ip::make_address("127.0.0.1"), port});
  }
  REQUIRE(thermocell::test::eventually([&] { return server.statistics()["clients"] == site.config.max_clients; }, 2000ms));
  const Reply refused = get(port, "/");
  CHECK(refused.status == 503);
  CHECK(refused.body.find("4 clients") != std::string::npos);
  held.pop_back();
  REQUIRE(thermocell::test::eventually([&] { return server.statistics()["clients"] < site.config.max_clients; }, 2000ms));
  CHECK(get(port, "/").status == 200);
  CHECK(server.statistics()["refused"] == 1);
}

TEST_CASE("The WebSocket pushes the status when it changes", "[web]") {
  Site site;
  site.board.status.set(std::make_shared<const std::string>(R"({"state":"Idle"})"));
  WebServer server(site.config, site.jobs(), site.board);
  asio::io_context io;
  beast::websocket::stream<tcp::socket> ws(io);
  ws.next_layer().connect({asio::ip::make_address("127.0.0.1"), server.port()});
  ws.handshake("127.0.0.1", "/ws");
  beast::flat_buffer buffer;
  ws.read(buffer);
  CHECK(beast::buffers_to_string(buffer.data()) == R"({"state":"Idle"})");
  buffer.consume(buffer.size());
  site.board.status.set(std::make_shared<const std::string>(R"({"state":"Execute"})"));
  ws.read(buffer);
  CHECK(beast::buffers_to_string(buffer.data()) == R"({"state":"Execute"})");
  CHECK(server.statistics()["websockets"] == 1);

  // A message larger than the server takes ends that socket, not the server.
  ws.write(asio::buffer(std::string(10'000, 'x')));
  beast::error_code ec;
  buffer.consume(buffer.size());
  ws.read(buffer, ec);
  CHECK(ec);
  CHECK(get(server.port(), "/").status == 200);
}

TEST_CASE("The web server names its address when it cannot listen, and the page's files when they are missing", "[web]") {
  Site site;
  WebServer first(site.config, site.jobs(), site.board);
  site.config.port = first.port();
  CHECK_THROWS_WITH(WebServer(site.config, site.jobs(), site.board),
                    Catch::Contains("web server 127.0.0.1:" + std::to_string(first.port())));
  site.config.port = 0;
  site.config.assets = site.dir.path() / "jobs";
  CHECK_THROWS_WITH(WebServer(site.config, site.jobs(), site.board), Catch::Contains("index.html"));
}
