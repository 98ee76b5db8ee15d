#pragma once

#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

// Debian's Chromium, headless, driven over the DevTools protocol (CDP) on loopback:
// the browser tests load the live page, read what it shows, click and take
// screenshots as a person would. The protocol's commands are JSON over a WebSocket
// ("Chrome DevTools Protocol", chromedevtools.github.io/devtools-protocol):
// Page.navigate, Runtime.evaluate, Page.captureScreenshot.
namespace thermocell::test {

class Chromium {
 public:
  static constexpr const char* kBinary = "/usr/bin/chromium";
  static bool available() { return ::access(kBinary, X_OK) == 0; }

  // Starts the browser with a profile of its own in `profile` and a window of
  // width x height; waits up to 30 s for its DevTools endpoint.
  Chromium(const std::filesystem::path& profile, int width, int height) {
    std::filesystem::create_directories(profile);
    const std::string log = (profile / "chromium.log").string();
    const std::string profile_arg = "--user-data-dir=" + profile.string();
    const std::string size_arg = "--window-size=" + std::to_string(width) + "," + std::to_string(height);
    pid_ = ::fork();
    if (pid_ < 0) throw std::runtime_error("fork failed");
    if (pid_ == 0) {
      const int out = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      ::dup2(out, 1);
      ::dup2(out, 2);
      std::vector<const char*> argv = {kBinary, "--headless", "--remote-debugging-port=0", "--remote-debugging-address=127.0.0.1",
                                       profile_arg.c_str(), size_arg.c_str(),
                                       // WebGL on the CPU: no GPU on a CI runner.
                                       "--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--no-first-run",
                                       "--no-default-browser-check", "--disable-background-networking", "--disable-extensions",
                                       // It loads only the daemon's page on loopback; as root, or in a container
                                       // without user namespaces, Chromium does not start with its sandbox.
                                       "--no-sandbox"};
      argv.push_back("about:blank");
      argv.push_back(nullptr);
      ::execv(kBinary, const_cast<char* const*>(argv.data()));
      _exit(127);
    }
    // Chromium writes the port it chose into DevToolsActivePort once it listens.
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    const auto port_file = profile / "DevToolsActivePort";
    while (port_ == 0) {
      if (std::chrono::steady_clock::now() > until) throw std::runtime_error("Chromium did not open its DevTools port within 30 s; see " + log);
      std::ifstream in(port_file);
      int port = 0;
      if (in >> port && port > 0) port_ = static_cast<unsigned short>(port);
      else std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    connect_to_page();
  }

  ~Chromium() {
    boost::system::error_code ignored;
    if (ws_) ws_->next_layer().close(ignored);
    if (pid_ > 0) {
      ::kill(pid_, SIGTERM);
      int status = 0;
      ::waitpid(pid_, &status, 0);
    }
  }
  Chromium(const Chromium&) = delete;
  Chromium& operator=(const Chromium&) = delete;

  // One CDP command and its result; throws on a protocol error or after `timeout`.
  nlohmann::json call(const std::string& method, const nlohmann::json& params = nlohmann::json::object(),
                      std::chrono::milliseconds timeout = std::chrono::milliseconds(20000)) {
    const int id = ++next_id_;
    const std::string request = nlohmann::json{{"id", id}, {"method", method}, {"params", params}}.dump();
    run(timeout, [&](auto done) { ws_->async_write(boost::asio::buffer(request), [done](auto ec, std::size_t) { done(ec); }); });
    for (;;) {
      boost::beast::flat_buffer buffer;
      run(timeout, [&](auto done) { ws_->async_read(buffer, [done](auto ec, std::size_t) { done(ec); }); });
      const auto message = nlohmann::json::parse(boost::beast::buffers_to_string(buffer.data()));
      if (!message.contains("id") || message["id"] != id) continue;  // an event, or a late answer
      if (message.contains("error")) throw std::runtime_error(method + ": " + message["error"].dump());
      return message["result"];
    }
  }

  void navigate(const std::string& url) { call("Page.navigate", {{"url", url}}); }

  // The value of a JavaScript expression in the page (a promise is awaited).
  nlohmann::json evaluate(const std::string& expression) {
    const auto result = call("Runtime.evaluate", {{"expression", expression}, {"returnByValue", true}, {"awaitPromise", true}});
    if (result.contains("exceptionDetails")) throw std::runtime_error("in the page: " + result["exceptionDetails"].dump());
    return result["result"].value("value", nlohmann::json());
  }

  // The viewport as a PNG file's bytes.
  std::string screenshot_png() {
    const auto result = call("Page.captureScreenshot", {{"format", "png"}});
    return decode_base64(result["data"].get<std::string>());
  }

  // A left click at a point of the viewport, as the mouse gives it.
  void click(double x, double y) {
    for (const char* type : {"mousePressed", "mouseReleased"}) {
      call("Input.dispatchMouseEvent", {{"type", type}, {"x", x}, {"y", y}, {"button", "left"}, {"clickCount", 1}});
    }
  }

 private:
  template <class Start>
  void run(std::chrono::milliseconds timeout, Start start) {
    boost::system::error_code result;
    bool finished = false;
    io_.restart();
    start([&](boost::system::error_code ec) {
      result = ec;
      finished = true;
    });
    io_.run_for(timeout);
    if (!finished) {
      boost::system::error_code ignored;
      if (ws_) ws_->next_layer().close(ignored);
      io_.run_for(std::chrono::milliseconds(200));  // lets the cancelled operation complete
      throw std::runtime_error("Chromium did not answer within " + std::to_string(timeout.count()) + " ms");
    }
    if (result) throw std::runtime_error("DevTools connection: " + result.message());
  }

  void connect_to_page() {
    namespace http = boost::beast::http;
    boost::asio::ip::tcp::socket socket(io_);
    socket.connect({boost::asio::ip::make_address("127.0.0.1"), port_});
    http::request<http::empty_body> request(http::verb::get, "/json/list", 11);
    request.set(http::field::host, "127.0.0.1");
    http::write(socket, request);
    boost::beast::flat_buffer buffer;
    http::response<http::string_body> response;
    http::read(socket, buffer, response);
    std::string target;
    for (const auto& t : nlohmann::json::parse(response.body())) {
      if (t.value("type", "") == "page") target = t.value("webSocketDebuggerUrl", "");
    }
    if (target.empty()) throw std::runtime_error("Chromium lists no page: " + response.body());
    const std::string path = target.substr(target.find('/', std::string("ws://").size()));
    ws_.emplace(io_);
    ws_->next_layer().connect({boost::asio::ip::make_address("127.0.0.1"), port_});
    ws_->read_message_max(64 * 1024 * 1024);  // screenshots
    ws_->handshake("127.0.0.1:" + std::to_string(port_), path);
    call("Page.enable");
    call("Runtime.enable");
  }

  static std::string decode_base64(const std::string& in) {
    std::string out;
    int bits = 0, value = 0;
    for (const char c : in) {
      int digit;
      if (c >= 'A' && c <= 'Z') digit = c - 'A';
      else if (c >= 'a' && c <= 'z') digit = c - 'a' + 26;
      else if (c >= '0' && c <= '9') digit = c - '0' + 52;
      else if (c == '+') digit = 62;
      else if (c == '/') digit = 63;
      else continue;  // '=' and line breaks
      value = (value << 6) | digit;
      bits += 6;
      if (bits >= 8) {
        bits -= 8;
        out.push_back(static_cast<char>((value >> bits) & 0xFF));
      }
    }
    return out;
  }

  pid_t pid_ = -1;
  unsigned short port_ = 0;
  boost::asio::io_context io_;
  std::optional<boost::beast::websocket::stream<boost::asio::ip::tcp::socket>> ws_;
  int next_id_ = 0;
};

}  // namespace thermocell::test
