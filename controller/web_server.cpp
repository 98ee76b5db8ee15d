#include "controller/web_server.hpp"

#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include <opencv2/core.hpp>

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "core/error.hpp"
#include "core/logging.hpp"
#include "reconstruction/model/image_png.hpp"

namespace thermocell::controller {
namespace fs = std::filesystem;
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;
using nlohmann::json;

namespace {

// Holds one of max_clients while its session lives.
class ClientSlot {
 public:
  explicit ClientSlot(WebServer::Counters& counters) : counters_(counters) { ++counters_.clients; }
  ~ClientSlot() { --counters_.clients; }
  ClientSlot(const ClientSlot&) = delete;
  ClientSlot& operator=(const ClientSlot&) = delete;

 private:
  WebServer::Counters& counters_;
};

const char* mime_type(const fs::path& file) {
  const std::string ext = file.extension().string();
  if (ext == ".html") return "text/html; charset=utf-8";
  if (ext == ".js") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".json") return "application/json";
  if (ext == ".glb") return "model/gltf-binary";
  if (ext == ".png") return "image/png";
  if (ext == ".pdf") return "application/pdf";
  if (ext == ".yaml" || ext == ".txt" || ext == ".log" || ext == ".jsonl") return "text/plain; charset=utf-8";
  return "application/octet-stream";
}

// The request target's path, %-decoded, or nothing when it is not one this server
// could serve: not absolute, a NUL, a backslash, or a segment "." / ".." or hidden.
std::optional<std::string> clean_path(std::string_view target) {
  target = target.substr(0, target.find_first_of("?#"));
  if (target.empty() || target.front() != '/') return std::nullopt;
  std::string path;
  for (std::size_t i = 0; i < target.size(); ++i) {
    char c = target[i];
    if (c == '%') {
      if (i + 2 >= target.size()) return std::nullopt;
      const auto hex = [](char h) -> int {
        if (h >= '0' && h <= '9') return h - '0';
        if (h >= 'a' && h <= 'f') return h - 'a' + 10;
        if (h >= 'A' && h <= 'F') return h - 'A' + 10;
        return -1;
      };
      const int hi = hex(target[i + 1]), lo = hex(target[i + 2]);
      if (hi < 0 || lo < 0) return std::nullopt;
      c = static_cast<char>(hi * 16 + lo);
      i += 2;
    }
    if (c == '\0' || c == '\\') return std::nullopt;
    path.push_back(c);
  }
  std::size_t start = 1;
  while (start <= path.size()) {
    const std::size_t end = std::min(path.find('/', start), path.size());
    const std::string_view segment = std::string_view(path).substr(start, end - start);
    if (!segment.empty() && segment.front() == '.') return std::nullopt;
    start = end + 1;
  }
  return path;
}

// `relative` inside `root`, as a regular file, after symbolic links: or nothing.
std::optional<fs::path> file_inside(const fs::path& root, std::string_view relative) {
  std::error_code ec;
  const fs::path base = fs::canonical(root, ec);
  if (ec) return std::nullopt;
  const fs::path file = fs::canonical(base / fs::path(std::string(relative)), ec);
  if (ec || !fs::is_regular_file(file, ec)) return std::nullopt;
  const auto [end, _] = std::mismatch(base.begin(), base.end(), file.begin(), file.end());
  if (end != base.end()) return std::nullopt;
  return file;
}

std::string frame_png(const drivers::LiveFrame& frame) {
  cv::Mat image(frame.height, frame.width, CV_32FC1);
  for (int y = 0; y < frame.height; ++y) {
    float* row = image.ptr<float>(y);
    for (int x = 0; x < frame.width; ++x) {
      row[x] = frame.pixels[static_cast<std::size_t>(y) * static_cast<std::size_t>(frame.width) + static_cast<std::size_t>(x)];
    }
  }
  return color_png(image, percentile_colors(image));
}

json preview_json(const ModelPreview& p) {
  json layers = json::array();
  for (const auto& l : p.layers) {
    layers.push_back({{"frequency_hz", l.frequency_hz}, {"depth_mm", l.depth_mm}, {"range_deg", l.range_deg}});
  }
  json images = json::array();
  for (const auto& [name, png] : p.field_images) images.push_back(name);
  return {{"job", p.job}, {"fields", p.fields}, {"vertices", p.vertices}, {"triangles", p.triangles},
          {"layers", layers}, {"last_field", p.last_field}, {"field_images", images}};
}

// The number in "N.ext" at the end of a path, or nothing.
std::optional<std::size_t> index_in(std::string_view name, std::string_view ext) {
  if (name.size() <= ext.size() || name.substr(name.size() - ext.size()) != ext) return std::nullopt;
  name.remove_suffix(ext.size());
  std::size_t n = 0;
  for (const char c : name) {
    if (c < '0' || c > '9' || n > 100'000) return std::nullopt;
    n = n * 10 + static_cast<std::size_t>(c - '0');
  }
  return name.empty() ? std::nullopt : std::optional<std::size_t>(n);
}

class WebSocketSession : public std::enable_shared_from_this<WebSocketSession> {
 public:
  WebSocketSession(beast::tcp_stream stream, WebServer::Site& site)
      : ws_(std::move(stream)), timer_(ws_.get_executor()), site_(site), slot_(site.counters) {}

  // The upgrade request is kept: the handshake reads it until it completes.
  void run(http::request<http::string_body> request) {
    request_ = std::move(request);
    beast::get_lowest_layer(ws_).expires_never();
    websocket::stream_base::timeout timeout = websocket::stream_base::timeout::suggested(beast::role_type::server);
    timeout.handshake_timeout = std::chrono::seconds(5);
    timeout.idle_timeout = std::chrono::seconds(30);  // pinged at half of it; a peer that never answers is gone
    ws_.set_option(timeout);
    ws_.read_message_max(4096);  // the page sends nothing; a client that does gets little room
    ++site_.counters.websockets;
    ws_.async_accept(request_, [self = shared_from_this()](const beast::error_code& ec) {
      if (ec) return self->close();
      self->read();
      self->tick();
    });
  }

 private:
  void read() {
    ws_.async_read(input_, [self = shared_from_this()](const beast::error_code& ec, std::size_t) {
      if (ec) return self->close();
      self->input_.consume(self->input_.size());
      self->read();
    });
  }

  void tick() {
    if (closed_) return;
    if (writing_) {
      if (std::chrono::steady_clock::now() - write_started_ > WebServer::kWriteTimeout) {
        ++site_.counters.cut;
        return close();
      }
    } else if (const std::uint64_t version = site_.board.status.version(); version != sent_version_) {
      if (const auto status = site_.board.status.get()) {
        output_ = *status;
        sent_version_ = version;
        writing_ = true;
        write_started_ = std::chrono::steady_clock::now();
        ws_.text(true);
        ws_.async_write(asio::buffer(output_), [self = shared_from_this()](const beast::error_code& ec, std::size_t) {
          self->writing_ = false;
          if (ec) self->close();
        });
      }
    }
    timer_.expires_after(WebServer::kPushInterval);
    timer_.async_wait([self = shared_from_this()](const beast::error_code& ec) {
      if (!ec) self->tick();
    });
  }

  void close() {
    if (closed_) return;
    closed_ = true;
    timer_.cancel();
    beast::error_code ignored;
    beast::get_lowest_layer(ws_).socket().close(ignored);
  }

  websocket::stream<beast::tcp_stream> ws_;
  http::request<http::string_body> request_;
  asio::steady_timer timer_;
  WebServer::Site& site_;
  ClientSlot slot_;
  beast::flat_buffer input_;
  std::string output_;
  std::uint64_t sent_version_ = 0;  // the board's versions start at 1
  bool writing_ = false;
  bool closed_ = false;
  std::chrono::steady_clock::time_point write_started_;
};

class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(tcp::socket socket, WebServer::Site& site) : stream_(std::move(socket)), site_(site), slot_(site.counters) {}

  void start(bool refuse) {
    if (refuse) {
      ++site_.counters.refused;
      return send_text(http::status::service_unavailable,
                       std::to_string(site_.config.max_clients) + " clients are connected already; try again shortly", 11,
                       true);
    }
    read();
  }

 private:
  void read() {
    parser_.emplace();
    parser_->header_limit(WebServer::kMaxHeaderBytes);
    parser_->body_limit(0);  // GET and HEAD carry none
    stream_.expires_after(std::chrono::milliseconds(site_.config.request_timeout_ms));
    http::async_read(stream_, buffer_, *parser_, [self = shared_from_this()](const beast::error_code& ec, std::size_t) {
      self->on_read(ec);
    });
  }

  void on_read(const beast::error_code& ec) {
    if (ec == http::error::end_of_stream || ec == asio::error::connection_reset || ec == asio::error::eof) return close();
    if (ec == beast::error::timeout) {
      ++site_.counters.cut;  // a request not complete in time, or an idle keep-alive client
      return close();
    }
    if (ec) {
      ++site_.counters.cut;
      if (ec == http::error::header_limit || ec == http::error::buffer_overflow) return send_text(http::status::request_header_fields_too_large, "request headers over 8 KiB", 11, true);
      if (ec == http::error::body_limit) return send_text(http::status::payload_too_large, "this server takes no request body", 11, true);
      return send_text(http::status::bad_request, "not an HTTP/1.1 request: " + ec.message(), 11, true);
    }
    ++site_.counters.requests;
    handle(parser_->get());
  }

  void handle(http::request<http::string_body>& request) {
    const unsigned version = request.version();
    const bool keep_alive = request.keep_alive();
    const bool head = request.method() == http::verb::head;
    if (request.method() != http::verb::get && !head) {
      return send_text(http::status::method_not_allowed, "read-only: GET and HEAD only; the cell is commanded by the PLC and thermocellctl",
                       version, !keep_alive, "Allow", "GET, HEAD");
    }
    const auto path = clean_path(std::string_view(request.target().data(), request.target().size()));
    if (!path) return send_text(http::status::bad_request, "not a path this server serves", version, !keep_alive);
    if (*path == "/ws") {
      if (!websocket::is_upgrade(request)) return send_text(http::status::bad_request, "/ws is a WebSocket", version, !keep_alive);
      std::make_shared<WebSocketSession>(std::move(stream_), site_)->run(std::move(request));
      return;
    }
    const std::string_view p = *path;
    const auto starts = [&](std::string_view prefix) { return p.substr(0, prefix.size()) == prefix; };
    const auto rest = [&](std::string_view prefix) { return p.substr(prefix.size()); };
    const WebBoard& board = site_.board;
    if (p == "/api/status" || p == "/api/jobs") {
      const auto text = (p == "/api/status" ? board.status : board.jobs).get();
      if (!text) return send_text(http::status::service_unavailable, "the daemon is starting", version, !keep_alive);
      return send_bytes(*text, "application/json", version, keep_alive, head);
    }
    if (starts("/api/live/")) {
      if (p == "/api/live/frame.png") {
        const auto frame = board.live_frame ? board.live_frame() : nullptr;
        if (!frame) return send_text(http::status::not_found, "no camera frame yet", version, !keep_alive);
        if (frame != site_.encoded_frame) {
          site_.frame_png = frame_png(*frame);
          site_.encoded_frame = frame;
        }
        return send_bytes(site_.frame_png, "image/png", version, keep_alive, head);
      }
      const auto preview = board.preview.get();
      if (!preview) return send_text(http::status::not_found, "no field has been reconstructed yet", version, !keep_alive);
      if (p == "/api/live/model.json") return send_bytes(preview_json(*preview).dump(), "application/json", version, keep_alive, head);
      if (p == "/api/live/mesh.bin") return send_bytes(*preview->mesh, "application/octet-stream", version, keep_alive, head);
      if (const auto n = index_in(rest("/api/live/layer/"), ".rgb"); starts("/api/live/layer/") && n && *n < preview->layers.size()) {
        return send_bytes(preview->layers[*n].rgb, "application/octet-stream", version, keep_alive, head);
      }
      if (const auto n = index_in(rest("/api/live/field/"), ".png"); starts("/api/live/field/") && n && *n < preview->field_images.size()) {
        return send_bytes(preview->field_images[*n].second, "image/png", version, keep_alive, head);
      }
      return send_text(http::status::not_found, std::string(p) + ": no such live resource", version, !keep_alive);
    }
    std::optional<fs::path> file;
    if (p == "/") {
      file = file_inside(site_.assets, "index.html");
    } else if (starts("/three/")) {
      if (p.size() > 3 && p.substr(p.size() - 3) == ".js") file = file_inside(site_.config.three_js, rest("/three/"));
    } else if (starts("/jobs/")) {
      file = file_inside(site_.jobs_root, rest("/jobs/"));
    } else if (p.find('/', 1) == std::string_view::npos) {
      file = file_inside(site_.assets, p.substr(1));
    }
    if (!file) return send_text(http::status::not_found, std::string(p) + ": not found", version, !keep_alive);
    send_file(*file, version, keep_alive, head);
  }

  template <class Body>
  void send(std::shared_ptr<http::response<Body>> response) {
    stream_.expires_after(WebServer::kWriteTimeout);
    http::async_write(stream_, *response, [self = shared_from_this(), response](const beast::error_code& ec, std::size_t) {
      if (ec == beast::error::timeout) ++self->site_.counters.cut;
      if (ec) return self->close();
      if (response->need_eof()) return self->linger();
      self->read();
    });
  }

  // After the last reply: our side shut, what the client still sends read and
  // dropped for a moment (at most 64 KiB, 1 s). Closing with its bytes unread would
  // reset the connection, and the client could lose the reply that says why.
  void linger() {
    beast::error_code ignored;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ignored);
    stream_.expires_after(std::chrono::seconds(1));
    drain(0);
  }
  void drain(std::size_t drained) {
    if (drained > 64 * 1024) return close();
    stream_.async_read_some(asio::buffer(discard_), [self = shared_from_this(), drained](const beast::error_code& ec, std::size_t n) {
      if (ec) return self->close();
      self->drain(drained + n);
    });
  }

  void send_text(http::status status, std::string text, unsigned version, bool close_after, const char* header = nullptr,
                 const char* value = nullptr) {
    auto response = std::make_shared<http::response<http::string_body>>(status, version);
    response->set(http::field::content_type, "text/plain; charset=utf-8");
    response->set(http::field::cache_control, "no-store");
    if (header != nullptr) response->set(header, value);
    response->body() = std::move(text) + "\n";
    response->keep_alive(!close_after);
    response->prepare_payload();
    send(response);
  }

  void send_bytes(std::string bytes, const char* type, unsigned version, bool keep_alive, bool head) {
    auto response = std::make_shared<http::response<http::string_body>>(http::status::ok, version);
    response->set(http::field::content_type, type);
    response->set(http::field::cache_control, "no-store");  // live: every request is the state now
    response->keep_alive(keep_alive);
    response->content_length(bytes.size());
    if (!head) response->body() = std::move(bytes);
    send(response);
  }

  void send_file(const fs::path& file, unsigned version, bool keep_alive, bool head) {
    http::file_body::value_type body;
    beast::error_code ec;
    body.open(file.c_str(), beast::file_mode::scan, ec);
    if (ec) return send_text(http::status::not_found, file.filename().string() + ": " + ec.message(), version, !keep_alive);
    const std::uint64_t size = body.size();
    if (head) {
      auto response = std::make_shared<http::response<http::empty_body>>(http::status::ok, version);
      response->set(http::field::content_type, mime_type(file));
      response->content_length(size);
      response->keep_alive(keep_alive);
      return send(response);
    }
    auto response = std::make_shared<http::response<http::file_body>>(
        std::piecewise_construct, std::make_tuple(std::move(body)), std::make_tuple(http::status::ok, version));
    response->set(http::field::content_type, mime_type(file));
    response->content_length(size);
    response->keep_alive(keep_alive);
    send(response);
  }

  void close() {
    beast::error_code ignored;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ignored);
    stream_.socket().close(ignored);
  }

  beast::tcp_stream stream_;
  WebServer::Site& site_;
  ClientSlot slot_;
  beast::flat_buffer buffer_{WebServer::kMaxHeaderBytes};
  std::array<char, 4096> discard_{};
  std::optional<http::request_parser<http::string_body>> parser_;
};

}  // namespace

WebServer::WebServer(const config::WebConfig& config, fs::path jobs_root, WebBoard& board)
    : site_{config, std::move(jobs_root), find_web_assets(config.assets), board, {}, nullptr, {}},
      acceptor_(io_, {"web", "web server " + config.address + ":" + std::to_string(config.port), {},
                      static_cast<std::size_t>(config.max_clients)}) {
  const Endpoint endpoint{config.address, static_cast<std::uint16_t>(config.port)};
  if (const boost::system::error_code ec = listen_on(acceptor_.listener(), endpoint, asio::socket_base::max_listen_connections)) {
    throw Error("web server " + endpoint.to_string() + ": " + ec.message());
  }
  port_ = acceptor_.listener().local_endpoint().port();
  // Over max_clients a client is answered 503 and closed, by its session.
  acceptor_.start({.peer = [this](tcp::socket socket) { std::make_shared<HttpSession>(std::move(socket), site_)->start(false); },
                   .sessions = [this] { return site_.counters.clients.load(); },
                   .busy = [this](tcp::socket socket) { std::make_shared<HttpSession>(std::move(socket), site_)->start(true); }});
  thread_ = std::thread([this] {
    for (;;) {
      try {
        io_.run();
        return;
      } catch (const std::exception& e) {
        // A request's handler failed (a PNG not encoded, say): that client is dropped,
        // the others and the cell go on.
        logging::get("web")->error("a request failed: {}", e.what());
      }
    }
  });
  logging::get("web")->info("serving the live page on http://{}:{}/ from {}", config.address, port_, site_.assets.string());
  if (std::error_code ec; !fs::exists(config.three_js / "three.min.js", ec)) {
    logging::get("web")->warn("no three.js in {} (Debian's libjs-three): the page shows no 3D model", config.three_js.string());
  }
}

// The sessions left are destroyed with io_, after the thread: their sockets close then.
WebServer::~WebServer() {
  io_.stop();
  thread_.join();
}

json WebServer::statistics() const {
  return {{"listen", site_.config.address + ":" + std::to_string(port_)},
          {"clients", site_.counters.clients.load()},
          {"requests", site_.counters.requests.load()},
          {"websockets", site_.counters.websockets.load()},
          {"refused", site_.counters.refused.load()},
          {"cut", site_.counters.cut.load()}};
}

fs::path find_web_assets(const fs::path& configured) {
  std::vector<fs::path> candidates;
  if (!configured.empty()) {
    candidates.push_back(configured);
  } else {
    std::error_code ec;
    const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
    if (!ec) candidates.push_back(exe.parent_path().parent_path() / "share" / "thermocell" / "web");
#ifdef THERMOCELL_SOURCE_WEB_DIR
    candidates.emplace_back(THERMOCELL_SOURCE_WEB_DIR);
#endif
  }
  std::string tried;
  for (const fs::path& dir : candidates) {
    std::error_code ec;
    if (fs::is_regular_file(dir / "index.html", ec)) return dir;
    tried += (tried.empty() ? "" : ", ") + dir.string();
  }
  throw Error("web server: the page's files (index.html) are in none of: " + tried);
}

}  // namespace thermocell::controller
