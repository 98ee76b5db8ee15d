#include "controller/operator_socket.hpp"

#include <boost/asio/read_until.hpp>
#include <boost/asio/write.hpp>

#include <sys/stat.h>

#include <cerrno>
#include <cstring>
#include <istream>

#include "core/error.hpp"
#include "core/logging.hpp"

namespace thermocell::controller {
using boost::asio::local::stream_protocol;
using nlohmann::json;

OperatorSocket::OperatorSocket(boost::asio::io_context& io, std::filesystem::path path, Handler handler)
    : io_(io), path_(std::move(path)), handler_(std::move(handler)),
      acceptor_(io, {"controller", "operator socket " + path_.string(), {}, kMaxSessions}) {
  std::error_code fs_error;
  if (!path_.parent_path().empty()) std::filesystem::create_directories(path_.parent_path(), fs_error);
  std::filesystem::remove(path_, fs_error);
  try {
    acceptor_.listener().open();
    acceptor_.listener().bind(stream_protocol::endpoint(path_.string()));
    acceptor_.listener().listen();
  } catch (const boost::system::system_error& e) {
    throw Error("operator socket " + path_.string() + ": " + e.what());
  }
  if (::chmod(path_.c_str(), 0660) != 0) {
    throw Error("operator socket " + path_.string() + ": chmod 0660 failed: " + std::strerror(errno));
  }
  acceptor_.start({.peer = [this](stream_protocol::socket socket) { open_session(std::move(socket), false); },
                   .sessions = [this] { return sessions_.size(); },
                   .busy = [this](stream_protocol::socket socket) { open_session(std::move(socket), true); }});
  acceptor_.sweep_every(std::chrono::milliseconds(500), [this] { sweep_sessions(); });
}

OperatorSocket::~OperatorSocket() {
  boost::system::error_code ec;
  acceptor_.close();
  // The loop has stopped (see the header): the completions still queued for these
  // sockets are destroyed with it, never run.
  for (Session& session : sessions_) session.socket.close(ec);
  std::error_code fs_error;
  std::filesystem::remove(path_, fs_error);
}

// Over the cap, the client is told why in a line before it is closed.
void OperatorSocket::open_session(stream_protocol::socket socket, bool busy) {
  sessions_.emplace_back(std::move(socket));
  const SessionRef session = std::prev(sessions_.end());
  if (busy) {
    return reply(session, {{"ok", false}, {"error", "busy: " + std::to_string(kMaxSessions) + " operator clients are connected already"}}, false);
  }
  read(session);
}

void OperatorSocket::read(SessionRef session) {
  boost::asio::async_read_until(session->socket, session->input, '\n', [this, session](const boost::system::error_code& ec, std::size_t) {
    if (ec) {
      if (ec == boost::asio::error::not_found) {
        return reply(session, {{"ok", false}, {"error", "request line longer than 64 KiB"}}, false);
      }
      return close_session(session);  // hung up, or closed by the sweep
    }
    session->last_bytes = std::chrono::steady_clock::now();
    std::istream in(&session->input);
    std::string line;
    std::getline(in, line);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    json answer;
    const json request = json::parse(line, nullptr, false);  // invalid UTF-8 is a parse error too
    if (request.is_discarded()) {
      answer = {{"ok", false}, {"error", "not a JSON object (or not UTF-8): " + line.substr(0, 200)}};
    } else {
      try {
        answer = handler_(request);
      } catch (const std::exception& e) {
        answer = {{"ok", false}, {"error", std::string("request failed: ") + e.what()}};
      }
    }
    reply(session, answer, true);
  });
}

void OperatorSocket::reply(SessionRef session, const json& answer, bool then_read) {
  // Bytes that are not UTF-8 (an echoed request, a file name) become U+FFFD
  // instead of throwing out of the event loop.
  session->output = answer.dump(-1, ' ', false, json::error_handler_t::replace) + "\n";
  boost::asio::async_write(session->socket, boost::asio::buffer(session->output),
                           [this, session, then_read](const boost::system::error_code& ec, std::size_t) {
                             if (ec || !then_read) return close_session(session);
                             read(session);
                           });
}

void OperatorSocket::close_session(SessionRef session) {
  boost::system::error_code ignored;
  session->socket.close(ignored);
  sessions_.erase(session);
}

void OperatorSocket::sweep_sessions() {
  const auto now = std::chrono::steady_clock::now();
  for (Session& session : sessions_) {
    const bool partial = session.input.size() > 0 && now - session.last_bytes > kPartialLineTimeout;
    if (partial || now - session.last_bytes > kIdleTimeout) {
      acceptor_.session_ended("a client", partial ? "a request line left unfinished for 5 s" : "silent for 10 min");
      // Closing cancels the pending read or write; its completion erases the session.
      boost::system::error_code ignored;
      session.socket.close(ignored);
    }
  }
}

}  // namespace thermocell::controller
