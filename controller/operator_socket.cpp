#include "controller/operator_socket.hpp"

#include <boost/asio/read_until.hpp>
#include <boost/asio/streambuf.hpp>
#include <boost/asio/write.hpp>

#include <sys/stat.h>

#include <cerrno>
#include <cstring>
#include <istream>
#include <memory>

#include "core/error.hpp"
#include "core/logging.hpp"

namespace thermocell::controller {
using boost::asio::local::stream_protocol;
using nlohmann::json;

namespace {

// One client: read a line, answer it, read the next, until the client hangs up.
struct Session : std::enable_shared_from_this<Session> {
  Session(stream_protocol::socket s, OperatorSocket::Handler h)
      : socket(std::move(s)), handler(std::move(h)), input(OperatorSocket::kMaxLine) {}

  void read() {
    boost::asio::async_read_until(socket, input, '\n', [self = shared_from_this()](const boost::system::error_code& ec, std::size_t) {
      if (ec) {
        if (ec == boost::asio::error::not_found) {
          self->reply({{"ok", false}, {"error", "request line longer than 64 KiB"}}, false);
        }
        return;  // hung up
      }
      std::istream in(&self->input);
      std::string line;
      std::getline(in, line);
      json answer;
      const json request = json::parse(line, nullptr, false);  // invalid UTF-8 is a parse error too
      if (request.is_discarded()) {
        answer = {{"ok", false}, {"error", "not a JSON object (or not UTF-8): " + line.substr(0, 200)}};
      } else {
        try {
          answer = self->handler(request);
        } catch (const std::exception& e) {
          answer = {{"ok", false}, {"error", std::string("request failed: ") + e.what()}};
        }
      }
      self->reply(answer, true);
    });
  }

  void reply(const json& answer, bool then_read) {
    // Bytes that are not UTF-8 (an echoed request, a file name) become U+FFFD
    // instead of throwing out of the event loop.
    auto text = std::make_shared<std::string>(answer.dump(-1, ' ', false, json::error_handler_t::replace) + "\n");
    boost::asio::async_write(socket, boost::asio::buffer(*text),
                             [self = shared_from_this(), text, then_read](const boost::system::error_code& ec, std::size_t) {
                               if (!ec && then_read) self->read();
                             });
  }

  stream_protocol::socket socket;
  OperatorSocket::Handler handler;
  boost::asio::streambuf input;
};

}  // namespace

OperatorSocket::OperatorSocket(boost::asio::io_context& io, std::filesystem::path path, Handler handler)
    : io_(io), path_(std::move(path)), handler_(std::move(handler)), acceptor_(io) {
  std::error_code fs_error;
  if (!path_.parent_path().empty()) std::filesystem::create_directories(path_.parent_path(), fs_error);
  std::filesystem::remove(path_, fs_error);
  try {
    acceptor_.open();
    acceptor_.bind(stream_protocol::endpoint(path_.string()));
    acceptor_.listen();
  } catch (const boost::system::system_error& e) {
    throw Error("operator socket " + path_.string() + ": " + e.what());
  }
  if (::chmod(path_.c_str(), 0660) != 0) {
    throw Error("operator socket " + path_.string() + ": chmod 0660 failed: " + std::strerror(errno));
  }
  accept();
}

OperatorSocket::~OperatorSocket() {
  boost::system::error_code ec;
  acceptor_.close(ec);
  std::error_code fs_error;
  std::filesystem::remove(path_, fs_error);
}

void OperatorSocket::accept() {
  acceptor_.async_accept([this](const boost::system::error_code& ec, stream_protocol::socket socket) {
    if (ec) {
      if (ec != boost::asio::error::operation_aborted) logging::get("controller")->warn("operator socket: {}", ec.message());
      if (ec == boost::asio::error::operation_aborted) return;
    } else {
      std::make_shared<Session>(std::move(socket), handler_)->read();
    }
    accept();
  });
}

}  // namespace thermocell::controller
