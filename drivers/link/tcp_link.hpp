#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/steady_timer.hpp>

#include <array>
#include <chrono>
#include <cstdint>
#include <deque>
#include <functional>
#include <optional>
#include <string>
#include <string_view>

#include "config/cell.hpp"
#include "core/acceptor.hpp"
#include "core/backoff.hpp"
#include "core/logging.hpp"
#include "drivers/device.hpp"

// The one TCP link under every TCP device driver (libfranka's single Network under
// every Robot::Impl): connect or accept, reconnect with a doubling backoff while
// the link is wanted, a bounded write queue, a bounded read buffer, a peer-address
// check, and the deadline of the request in flight. A driver adds its protocol on
// top: it frames the bytes `on_data` hands it and matches answers to requests.
//
// Clock policy for network timeouts: the link's own timers (connect, backoff, the
// reply to a request) run in real time. A peer's round trip does not get shorter
// when a dry run's clock runs 40 times fast, and a real peer does not slow down
// with a manual clock in a test. What a device operation waits for beyond the
// network (a robot's motion, a lamp run) carries the sequencer's Deadline on the
// injected clock, like the measurement it bounds.
namespace thermocell::drivers {

struct TcpLinkSettings {
  std::string name;              // "EKI", "projector", "lamps": what the logs and faults call the link
  FaultSource source = FaultSource::Robot;
  config::Endpoint endpoint;     // the peer, or where to listen in the server role
  bool server = false;           // the peer connects to us (EKI's server role)
  // Server role: the one address allowed to connect (empty: any). Compared as an
  // address, IPv4-mapped IPv6 included, before anything else is done with the peer.
  std::string allowed_peer;
  std::chrono::milliseconds connect_timeout{2000};
  std::chrono::milliseconds backoff_initial{100};
  std::chrono::milliseconds backoff_max{5000};
  std::size_t max_write_queue = 64;  // messages waiting to be written; more: the peer is not reading
  std::size_t max_read_chunk = 4096;
  bool keep_alive = false;           // TCP keep-alive on the socket

  void check() const;  // std::invalid_argument naming the member

  // A client link to `endpoint`, the other members at their defaults.
  static TcpLinkSettings to(std::string name, FaultSource source, config::Endpoint endpoint,
                            std::chrono::milliseconds connect_timeout);
};

struct TcpLinkStatistics {
  std::uint64_t connections = 0;
  std::uint64_t drops = 0;
  std::uint64_t refused_peers = 0;     // server role: connections from an address not allowed (the acceptor's count)
  std::uint64_t write_queue_full = 0;
  std::uint64_t reply_timeouts = 0;
};

// Lives on one event loop: call it from the loop's thread and destroy it only after
// the loop has stopped.
class TcpLink {
 public:
  struct Handlers {
    std::function<void()> up;                           // a connection is established (but the one open's `first` reports)
    std::function<void(std::string_view bytes)> data;   // bytes as they arrive
    std::function<void(const std::string& why)> down;   // the connection is gone; a new one follows while wanted
  };

  TcpLink(boost::asio::io_context& io, TcpLinkSettings settings);
  ~TcpLink();
  TcpLink(const TcpLink&) = delete;
  TcpLink& operator=(const TcpLink&) = delete;

  void set_handlers(Handlers handlers) { handlers_ = std::move(handlers); }

  // Wanted from now on: connects (or listens and accepts), and after every loss
  // connects again with a doubling backoff. `first` gets the first attempt's result
  // (in the server role: that it listens; the peer's connection comes through
  // Handlers::up); later connections are told through Handlers::up.
  void open(std::function<void(Result<>)> first = nullptr);
  // No longer wanted: closes the connection and the listener; no handler is called.
  void close();
  bool wanted() const { return wanted_; }
  bool up() const { return socket_.has_value(); }

  // Queues bytes for the peer. A Disconnected or, with a full queue, a Refused
  // fault instead of queuing.
  Result<> send(std::string bytes);
  // The driver's verdict that the connection is dead (no heartbeat answer, garbage):
  // closed, Handlers::down, and a new connection while wanted.
  void drop(const std::string& why);

  // The request in flight has `timeout` (real time) for its answer: `expired` runs
  // then, unless answered() comes first or the connection drops.
  void await_reply(std::chrono::milliseconds timeout, std::function<void()> expired);
  void answered();

  // Bumped on every connection and every loss: a callback holding an older one is stale.
  std::uint64_t generation() const { return generation_; }
  std::uint16_t listen_port() const;
  std::string peer() const { return settings_.endpoint.to_string(); }
  TcpLinkStatistics statistics() const {
    TcpLinkStatistics s = stats_;
    s.refused_peers = acceptor_.statistics().refused_peers;
    return s;
  }
  Fault fault(FaultStatus status, std::string detail) const { return {settings_.source, status, std::move(detail)}; }

 private:
  void connect();
  void listen();
  void connected(boost::asio::ip::tcp::socket socket);
  void read();
  void write_next();
  void lost(const std::string& why);
  void end_connection();
  void schedule_reconnect();
  void first_attempt(Result<> r);

  boost::asio::io_context& io_;
  TcpLinkSettings settings_;
  Handlers handlers_;
  bool wanted_ = false;
  Acceptor<boost::asio::ip::tcp> acceptor_;  // the server role's
  std::optional<boost::asio::ip::tcp::socket> socket_;
  std::uint64_t generation_ = 0;
  std::vector<char> read_buffer_;
  std::deque<std::string> write_queue_;
  boost::asio::steady_timer connect_timer_;
  boost::asio::steady_timer reconnect_timer_;
  boost::asio::steady_timer reply_timer_;
  std::uint64_t reply_request_ = 0;  // bumped by every await_reply, answer and loss
  Backoff backoff_;
  std::function<void(Result<>)> first_;
  TcpLinkStatistics stats_;
};

}  // namespace thermocell::drivers
