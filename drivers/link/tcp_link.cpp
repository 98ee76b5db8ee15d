#include "drivers/link/tcp_link.hpp"

#include <boost/asio/ip/address.hpp>
#include <boost/asio/write.hpp>

#include <algorithm>
#include <stdexcept>

#include "core/endpoint.hpp"
#include "core/logging.hpp"

namespace thermocell::drivers {
namespace asio = boost::asio;
using tcp = asio::ip::tcp;

void TcpLinkSettings::check() const {
  const auto require = [this](bool ok, const char* what) {
    if (!ok) throw std::invalid_argument("TcpLinkSettings for " + name + ": " + what);
  };
  require(!name.empty(), "name is empty");
  require(connect_timeout.count() > 0, "connect_timeout must be above 0");
  require(backoff_initial.count() > 0 && backoff_max >= backoff_initial, "backoff_initial must be above 0 and at most backoff_max");
  require(max_write_queue > 0, "max_write_queue must be above 0");
  require(max_read_chunk > 0, "max_read_chunk must be above 0");
  if (!allowed_peer.empty()) {
    boost::system::error_code ec;
    asio::ip::make_address(allowed_peer, ec);
    require(!ec, "allowed_peer is not an IP address");
  }
}

TcpLinkSettings TcpLinkSettings::to(std::string name, FaultSource source, config::Endpoint endpoint,
                                    std::chrono::milliseconds connect_timeout) {
  TcpLinkSettings s;
  s.name = std::move(name);
  s.source = source;
  s.endpoint = std::move(endpoint);
  s.connect_timeout = connect_timeout;
  return s;
}

TcpLink::TcpLink(asio::io_context& io, TcpLinkSettings settings)
    : io_(io),
      settings_((settings.check(), std::move(settings))),
      acceptor_(io, {settings_.name, settings_.name + " server " + settings_.endpoint.to_string(),
                     settings_.allowed_peer.empty() ? std::vector<std::string>{} : std::vector<std::string>{settings_.allowed_peer}, 0}),
      read_buffer_(settings_.max_read_chunk),
      connect_timer_(io),
      reconnect_timer_(io),
      reply_timer_(io),
      backoff_(settings_.backoff_initial, settings_.backoff_max) {}

TcpLink::~TcpLink() {
  handlers_ = {};
  close();
}

std::uint16_t TcpLink::listen_port() const {
  boost::system::error_code ec;
  return acceptor_.is_open() ? acceptor_.listener().local_endpoint(ec).port() : 0;
}

void TcpLink::open(std::function<void(Result<>)> first) {
  wanted_ = true;
  if (socket_) {
    if (first) first(Done{});
    return;
  }
  first_ = std::move(first);
  if (settings_.server) {
    listen();
  } else {
    reconnect_timer_.cancel();  // an attempt now, whatever the backoff was waiting for
    connect();
  }
}

void TcpLink::close() {
  wanted_ = false;
  first_ = nullptr;
  connect_timer_.cancel();
  reconnect_timer_.cancel();
  acceptor_.close();
  end_connection();
}

void TcpLink::first_attempt(Result<> r) {
  if (first_) std::exchange(first_, nullptr)(std::move(r));
}

// ---- client role ----

void TcpLink::connect() {
  boost::system::error_code ec;
  const auto address = asio::ip::make_address(settings_.endpoint.host, ec);
  if (ec) {
    first_attempt(fault(FaultStatus::ConfigurationError, "not an IP address: " + settings_.endpoint.host));
    return;
  }
  const std::uint64_t generation = ++generation_;
  auto socket = std::make_shared<tcp::socket>(io_);
  connect_timer_.expires_after(settings_.connect_timeout);
  connect_timer_.async_wait([socket](const boost::system::error_code& e) {
    if (e) return;
    boost::system::error_code ignored;
    socket->close(ignored);  // the connect below completes with operation_aborted
  });
  socket->async_connect({address, settings_.endpoint.port}, [this, socket, generation](const boost::system::error_code& e) {
    if (generation != generation_ || !wanted_) return;
    connect_timer_.cancel();
    if (e) {
      const std::string why = e == asio::error::operation_aborted
                                  ? "no connection to " + peer() + " within " + std::to_string(settings_.connect_timeout.count()) + " ms"
                                  : "cannot connect to " + peer() + ": " + e.message();
      logging::get(settings_.name)->debug("{}; retrying in {} ms", why, backoff_.peek().count());
      first_attempt(fault(e == asio::error::operation_aborted ? FaultStatus::Timeout : FaultStatus::Disconnected, why));
      schedule_reconnect();
      return;
    }
    connected(std::move(*socket));
  });
}

void TcpLink::schedule_reconnect() {
  if (!wanted_ || settings_.server) return;
  const std::uint64_t generation = generation_;
  reconnect_timer_.expires_after(backoff_.next());
  reconnect_timer_.async_wait([this, generation](const boost::system::error_code& e) {
    if (!e && generation == generation_ && wanted_ && !socket_) connect();
  });
}

// ---- server role ----

void TcpLink::listen() {
  if (!acceptor_.is_open()) {
    if (const boost::system::error_code ec = listen_on(acceptor_.listener(), settings_.endpoint)) {
      acceptor_.close();
      first_attempt(fault(FaultStatus::ConfigurationError, "cannot listen on " + peer() + ": " + ec.message()));
      return;
    }
    logging::get(settings_.name)->info("waiting for the peer on {}", peer());
  }
  first_attempt(Done{});
  // One peer: a new connection (the KRL program restarted) replaces the old one.
  acceptor_.start({.peer =
                       [this](tcp::socket peer) {
                         if (socket_) lost("the peer opened a new connection");
                         connected(std::move(peer));
                       },
                   .sessions = nullptr,
                   .busy = nullptr});
}

// ---- the connection ----

void TcpLink::connected(tcp::socket socket) {
  boost::system::error_code ignored;
  socket.set_option(tcp::no_delay(true), ignored);
  if (settings_.keep_alive) socket.set_option(asio::socket_base::keep_alive(true), ignored);
  socket_.emplace(std::move(socket));
  ++generation_;
  ++stats_.connections;
  write_queue_.clear();
  backoff_.reset();
  read();
  if (first_) {
    first_attempt(Done{});
  } else if (handlers_.up) {
    handlers_.up();
  }
}

void TcpLink::read() {
  const std::uint64_t generation = generation_;
  socket_->async_read_some(asio::buffer(read_buffer_), [this, generation](const boost::system::error_code& ec, std::size_t n) {
    if (generation != generation_ || !socket_) return;
    if (ec) {
      lost(ec == asio::error::eof ? peer() + " closed the connection" : ec.message());
      return;
    }
    if (handlers_.data) handlers_.data(std::string_view(read_buffer_.data(), n));
    if (generation == generation_ && socket_) read();
  });
}

Result<> TcpLink::send(std::string bytes) {
  if (!socket_) return fault(FaultStatus::Disconnected, "no link to " + peer());
  if (write_queue_.size() >= settings_.max_write_queue) {
    ++stats_.write_queue_full;
    return fault(FaultStatus::Refused, std::to_string(write_queue_.size()) + " messages already wait for " + peer() +
                                           ", which does not read them");
  }
  write_queue_.push_back(std::move(bytes));
  if (write_queue_.size() == 1) write_next();
  return Done{};
}

void TcpLink::write_next() {
  const std::uint64_t generation = generation_;
  asio::async_write(*socket_, asio::buffer(write_queue_.front()), [this, generation](const boost::system::error_code& ec, std::size_t) {
    if (generation != generation_ || !socket_) return;
    if (ec) {
      lost("write failed: " + ec.message());
      return;
    }
    write_queue_.pop_front();
    if (!write_queue_.empty()) write_next();
  });
}

void TcpLink::await_reply(std::chrono::milliseconds timeout, std::function<void()> expired) {
  // A timer that has already fired cannot be cancelled: its handler is queued.
  // The request's own number tells it that an answer (or a new request) came first.
  const std::uint64_t request = ++reply_request_;
  reply_timer_.expires_after(timeout);
  reply_timer_.async_wait([this, request, expired = std::move(expired)](const boost::system::error_code& ec) {
    if (ec || request != reply_request_) return;
    ++stats_.reply_timeouts;
    expired();
  });
}

void TcpLink::answered() {
  ++reply_request_;
  reply_timer_.cancel();
}

void TcpLink::drop(const std::string& why) {
  if (socket_) lost(why);
}

// Whatever was in flight on the connection is stale from here on.
void TcpLink::end_connection() {
  ++generation_;
  ++reply_request_;
  reply_timer_.cancel();
  boost::system::error_code ignored;
  if (socket_) {
    socket_->close(ignored);
    socket_.reset();
  }
  write_queue_.clear();
}

void TcpLink::lost(const std::string& why) {
  ++stats_.drops;
  end_connection();
  if (handlers_.down) handlers_.down(why);
  if (wanted_) schedule_reconnect();  // the server role's listener accepts the next peer on its own
}

}  // namespace thermocell::drivers
