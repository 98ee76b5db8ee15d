#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/steady_timer.hpp>

#include <chrono>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <type_traits>
#include <vector>

#include "core/logging.hpp"

// The one accept loop under every server of the cell: the PLC's Modbus server, the
// operator socket, the live page, TcpLink's server role (EKI) and the simulators.
// What each of them had written for itself, once:
//   - one accept always outstanding while listening;
//   - an accept that fails (a peer reset before it was taken, no descriptor left)
//     is tried again after `retry`, not at once, which would spin the loop;
//   - a peer not on the allow-list is closed before anything is done with it;
//   - over the session cap, the peer gets the server's last word (or is closed);
//   - a periodic sweep for the server to drop idle or half-sent sessions;
//   - refusals, accept errors and session ends logged throttled, so a storm of
//     connections cannot flood the log.
// The sessions themselves stay with each server: their protocols differ.
// Lives on one event loop: call it from the loop's thread, and destroy it only
// after the loop has stopped (its completions hold it). Closed, it may be opened
// and started again (TcpLink's server role listens while the link is wanted).
namespace thermocell {

struct AcceptorSettings {
  std::string logger;                      // the named logger: "plc", "controller", "web", ...
  std::string what;                        // what the log lines call the listener
  std::vector<std::string> allowed_peers;  // TCP: the addresses that may connect; empty: any
  std::size_t max_sessions = 0;            // 0: no cap
  std::chrono::milliseconds retry{100};
};

struct AcceptorStatistics {
  std::uint64_t accepted = 0;
  std::uint64_t refused_peers = 0;  // not on the allow-list, or gone before it was checked
  std::uint64_t refused_busy = 0;   // over the session cap
  std::uint64_t accept_errors = 0;
};

// Compared as addresses, an IPv4-mapped IPv6 peer as its IPv4 address. A list entry
// that is no address allows nothing (the configuration readers refuse it earlier).
bool address_allowed(const boost::asio::ip::address& peer, const std::vector<std::string>& allowed);

template <class Protocol>
class Acceptor {
 public:
  using Socket = typename Protocol::socket;

  struct Handlers {
    std::function<void(Socket)> peer;        // an allowed peer within the cap
    std::function<std::size_t()> sessions;   // how many are open now (with a cap)
    std::function<void(Socket)> busy;        // over the cap: the last word; empty: closed
  };

  Acceptor(boost::asio::io_context& io, AcceptorSettings settings)
      : settings_(std::move(settings)), acceptor_(io), retry_timer_(io), sweep_timer_(io) {}
  ~Acceptor() { close(); }
  Acceptor(const Acceptor&) = delete;
  Acceptor& operator=(const Acceptor&) = delete;

  // The listener itself, to open, bind and listen on (listen_on for TCP).
  typename Protocol::acceptor& listener() { return acceptor_; }
  const typename Protocol::acceptor& listener() const { return acceptor_; }
  bool is_open() const { return acceptor_.is_open(); }

  // Starts accepting on the open listener; safe to call again (one accept stays outstanding).
  void start(Handlers handlers) {
    handlers_ = std::move(handlers);
    accept();
  }
  // Calls `sweep` every `period` while listening.
  void sweep_every(std::chrono::milliseconds period, std::function<void()> sweep) {
    sweep_period_ = period;
    sweep_ = std::move(sweep);
    arm_sweep();
  }
  void close() {
    ++generation_;  // an accept that completed before the close is stale
    accepting_ = false;
    boost::system::error_code ignored;
    acceptor_.close(ignored);
    retry_timer_.cancel();
    sweep_timer_.cancel();
  }

  // A session's end, logged at most once a second with the count held back.
  void session_ended(const std::string& who, const std::string& why) {
    if (std::uint64_t held = 0; session_log_.allow(held)) {
      logging::get(settings_.logger)->info("{}: session with {} ended: {} ({} more ended since the last message)", settings_.what, who, why, held);
    }
  }

  const AcceptorStatistics& statistics() const { return stats_; }
  std::uint64_t refused() const { return stats_.refused_peers + stats_.refused_busy; }

 private:
  void accept() {
    if (accepting_ || !acceptor_.is_open()) return;
    accepting_ = true;
    acceptor_.async_accept([this, generation = generation_](const boost::system::error_code& ec, Socket socket) {
      // Closed: the server may be gone already, so nothing of `this` is touched.
      if (ec == boost::asio::error::operation_aborted) return;
      // An accept of a listener closed since (and perhaps opened again): close()
      // has reset the flag, and the peer it took is dropped with `socket`.
      if (generation != generation_) return;
      accepting_ = false;
      if (!acceptor_.is_open()) return;
      if (ec) return failed(ec);
      take(std::move(socket));
      accept();
    });
  }

  void failed(const boost::system::error_code& ec) {
    ++stats_.accept_errors;
    if (std::uint64_t held = 0; accept_log_.allow(held)) {
      logging::get(settings_.logger)->warn("{}: accept failed: {}; accepting again in {} ms ({} more since the last message)",
                                           settings_.what, ec.message(), settings_.retry.count(), held);
    }
    retry_timer_.expires_after(settings_.retry);
    retry_timer_.async_wait([this](const boost::system::error_code& e) {
      if (!e) accept();
    });
  }

  void take(Socket socket) {
    if (std::string who; !peer_allowed(socket, who)) {
      ++stats_.refused_peers;
      refuse("refused a connection from " + who + ": not an allowed peer");
      boost::system::error_code ignored;
      socket.close(ignored);
      return;
    }
    if (settings_.max_sessions > 0 && handlers_.sessions && handlers_.sessions() >= settings_.max_sessions) {
      ++stats_.refused_busy;
      refuse("refused a connection: " + std::to_string(settings_.max_sessions) + " sessions are open already");
      if (handlers_.busy) return handlers_.busy(std::move(socket));
      boost::system::error_code ignored;
      socket.close(ignored);
      return;
    }
    ++stats_.accepted;
    if (handlers_.peer) handlers_.peer(std::move(socket));
  }

  // Checked before anything that could throw: the peer may be gone already (a reset).
  bool peer_allowed(Socket& socket, std::string& who) const {
    if constexpr (std::is_same_v<Protocol, boost::asio::ip::tcp>) {
      boost::system::error_code ec;
      const auto from = socket.remote_endpoint(ec);
      if (ec) {
        who = "a peer already gone";
        return false;
      }
      who = from.address().to_string();
      return settings_.allowed_peers.empty() || address_allowed(from.address(), settings_.allowed_peers);
    } else {
      return true;  // a local socket: its file's permissions decide who connects
    }
  }

  void refuse(const std::string& message) {
    if (std::uint64_t held = 0; refused_log_.allow(held)) {
      logging::get(settings_.logger)->warn("{}: {} ({} more refused since the last message)", settings_.what, message, held);
    }
  }

  void arm_sweep() {
    sweep_timer_.expires_after(sweep_period_);
    sweep_timer_.async_wait([this](const boost::system::error_code& ec) {
      if (ec || !acceptor_.is_open()) return;
      sweep_();
      arm_sweep();
    });
  }

  AcceptorSettings settings_;
  typename Protocol::acceptor acceptor_;
  boost::asio::steady_timer retry_timer_;
  boost::asio::steady_timer sweep_timer_;
  Handlers handlers_;
  bool accepting_ = false;
  std::uint64_t generation_ = 0;
  std::chrono::milliseconds sweep_period_{500};
  std::function<void()> sweep_;
  AcceptorStatistics stats_;
  logging::Throttle accept_log_;
  logging::Throttle refused_log_;
  logging::Throttle session_log_{std::chrono::seconds(1)};
};

}  // namespace thermocell
