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
    : io_(io), path_(std::move(path)), handler_(std::move(handler)), acceptor_(io), accept_retry_timer_(io), sweep_timer_(io) {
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
  sweep_sessions();
}

OperatorSocket::~OperatorSocket() {
  boost::system::error_code ec;
  acceptor_.close(ec);
  accept_retry_timer_.cancel();
  sweep_timer_.cancel();
  // The loop has stopped (see the header): the completions still queued for these
  // sockets are destroyed with it, never run.
  for (Session& session : sessions_) session.socket.close(ec);
  std::error_code fs_error;
  std::filesystem::remove(path_, fs_error);
}

void OperatorSocket::accept() {
  acceptor_.async_accept([this](const boost::system::error_code& ec, stream_protocol::socket socket) {
    if (ec == boost::asio::error::operation_aborted || !acceptor_.is_open()) return;
    if (ec) {
      // Out of descriptors, most likely: accepting again at once would spin the loop.
      if (std::uint64_t held = 0; accept_log_.allow(held)) {
        logging::get("controller")->warn("operator socket {}: {}; accepting again in 100 ms ({} more since the last message)", path_.string(), ec.message(), held);
      }
      accept_retry_timer_.expires_after(std::chrono::milliseconds(100));
      accept_retry_timer_.async_wait([this](const boost::system::error_code& e) {
        if (!e) accept();
      });
      return;
    }
    sessions_.emplace_back(std::move(socket));
    const SessionRef session = std::prev(sessions_.end());
    if (sessions_.size() > kMaxSessions) {
      ++refused_;
      if (std::uint64_t held = 0; refused_log_.allow(held)) {
        logging::get("controller")->warn("operator socket: refused a client, {} are connected already ({} more since the last message)",
                                         kMaxSessions, held);
      }
      reply(session, {{"ok", false}, {"error", "busy: " + std::to_string(kMaxSessions) + " operator clients are connected already"}}, false);
    } else {
      read(session);
    }
    accept();
  });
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
  sweep_timer_.expires_after(std::chrono::milliseconds(500));
  sweep_timer_.async_wait([this](const boost::system::error_code& ec) {
    if (ec || !acceptor_.is_open()) return;
    const auto now = std::chrono::steady_clock::now();
    for (auto it = sessions_.begin(); it != sessions_.end();) {
      const SessionRef session = it++;
      const bool partial = session->input.size() > 0 && now - session->last_bytes > kPartialLineTimeout;
      if (partial || now - session->last_bytes > kIdleTimeout) {
        if (std::uint64_t held = 0; refused_log_.allow(held)) {
          logging::get("controller")->info("operator socket: dropped a client, {} ({} more since the last message)",
                                           partial ? "a request line left unfinished for 5 s" : "silent for 10 min", held);
        }
        // Closing cancels the pending read or write; its completion erases the session.
        boost::system::error_code ignored;
        session->socket.close(ignored);
      }
    }
    sweep_sessions();
  });
}

}  // namespace thermocell::controller
