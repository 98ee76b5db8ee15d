#pragma once

#include <boost/asio/io_context.hpp>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/asio_clock.hpp"
#include "drivers/link/tcp_link.hpp"

// The one queue of requests waiting for their answers on a TcpLink, under the
// projector (a line, its reply), the lamps (one Modbus transaction at a time) and
// EKI (moves and stops, matched by sequence number):
//   - requests go out in order, at most `max_in_flight` at once;
//   - each has a deadline on the injected clock; one whose deadline passed before
//     it could be sent fails unsent (kDeadlinePassedUnsent);
//   - with one in flight, its answer is bounded in real time by the shorter of
//     `reply_timeout` and what is left of its deadline: the network's bound, in
//     real time by the link's clock policy (tcp_link.hpp). With several in flight
//     (EKI), each waits for its deadline on the injected clock, like the motion it
//     bounds;
//   - a request that gets no answer in time goes to Hooks::expired, already out of
//     the queue; one whose send fails fails with the link's fault;
//   - fail_all, on link loss, ends every one, queued and in flight.
// A Request has `void fail(const Fault&)`. Every callback may queue again: a
// request is out of the queue before its callback runs. Lives on the link's loop.
namespace thermocell::drivers {

inline constexpr const char* kDeadlinePassedUnsent = "the request's deadline passed before it could be sent";

struct RequestQueueSettings {
  std::size_t max_in_flight = 1;
  std::chrono::milliseconds reply_timeout{0};  // with max_in_flight 1 only; 0: the deadline alone
};

template <class Request>
class RequestQueue {
 public:
  using Id = std::uint32_t;

  struct Hooks {
    std::function<Result<>(Id id, Request& request)> send;  // puts it on the wire
    // No answer in time. Unset: the request fails with `why`.
    std::function<void(Id id, Request request, const Fault& why)> expired;
  };

  RequestQueue(boost::asio::io_context& io, const Clock& clock, TcpLink& link, RequestQueueSettings settings, Hooks hooks)
      : io_(io), clock_(clock), link_(link), settings_(settings), hooks_(std::move(hooks)) {}
  RequestQueue(const RequestQueue&) = delete;
  RequestQueue& operator=(const RequestQueue&) = delete;

  // Queues it; it goes out when a place in flight is free. Returns its id, which
  // the protocol carries where it can (EKI's sequence, Modbus's transaction).
  Id push(Request request, Clock::time_point deadline) {
    const Id id = next_id_++;
    waiting_.push_back({id, Entry{std::move(request), deadline, nullptr}});
    pump();
    return id;
  }

  // An id no request will have, for a message sent outside the queue that the
  // protocol numbers too (EKI's state query).
  Id new_id() { return next_id_++; }

  // The request in flight with this id, or null: a late or foreign answer.
  Request* in_flight(Id id) {
    const auto it = in_flight_.find(id);
    return it == in_flight_.end() ? nullptr : &it->second.request;
  }
  // The oldest in flight, for a protocol whose answers carry no id (the projector's).
  std::optional<Id> oldest() const {
    if (in_flight_.empty()) return std::nullopt;
    return in_flight_.begin()->first;
  }
  // Its answer came: out of the queue and its timers stopped, `handle` runs with it,
  // then the next one goes out. False when none in flight has that id.
  template <class Handle>
  bool answer(Id id, Handle&& handle) {
    const auto it = in_flight_.find(id);
    if (it == in_flight_.end()) return false;
    Request request = remove(it);
    std::forward<Handle>(handle)(request);
    pump();
    return true;
  }
  // Every request `which` selects (all when unset), queued and in flight, fails with `e`.
  void fail_all(const Fault& e, const std::function<bool(const Request&)>& which = nullptr) {
    std::vector<Request> failed;
    for (auto it = in_flight_.begin(); it != in_flight_.end();) {
      if (which && !which(it->second.request)) {
        ++it;
        continue;
      }
      failed.push_back(remove(it++));
    }
    for (auto it = waiting_.begin(); it != waiting_.end();) {
      if (which && !which(it->second.request)) {
        ++it;
        continue;
      }
      failed.push_back(std::move(it->second.request));
      it = waiting_.erase(it);
    }
    for (Request& r : failed) r.fail(e);
    pump();
  }
  std::size_t count_in_flight(const std::function<bool(const Request&)>& which) const {
    std::size_t n = 0;
    for (const auto& [id, entry] : in_flight_) n += which(entry.request) ? 1 : 0;
    return n;
  }
  bool idle() const { return in_flight_.empty() && waiting_.empty(); }

  void pump() {
    while (in_flight_.size() < settings_.max_in_flight && !waiting_.empty()) {
      auto [id, entry] = std::move(waiting_.front());
      waiting_.pop_front();
      if (!link_.up()) {
        entry.request.fail(link_.fault(FaultStatus::Disconnected, "no link to " + link_.peer()));
        continue;
      }
      if (clock_.now() >= entry.deadline) {
        entry.request.fail(link_.fault(FaultStatus::Timeout, kDeadlinePassedUnsent));
        continue;
      }
      if (const Result<> sent = hooks_.send(id, entry.request); !sent.ok()) {
        entry.request.fail(sent.error());
        continue;
      }
      arm(id, entry);
      in_flight_.emplace(id, std::move(entry));
    }
  }

 private:
  struct Entry {
    Request request;
    Clock::time_point deadline;
    std::unique_ptr<AsioTimer> timer;  // several in flight: the deadline's
  };

  void arm(Id id, Entry& entry) {
    if (settings_.max_in_flight == 1 && settings_.reply_timeout.count() > 0) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(clock_.real_wait(entry.deadline - clock_.now()));
      const auto timeout = std::max(std::chrono::milliseconds(1), std::min(left, settings_.reply_timeout));
      link_.await_reply(timeout, [this, id, timeout] {
        expire(id, "no answer from " + link_.peer() + " within " + std::to_string(timeout.count()) + " ms");
      });
      return;
    }
    entry.timer = std::make_unique<AsioTimer>(io_);
    entry.timer->expires_at(entry.deadline);
    entry.timer->async_wait([this, id](const boost::system::error_code& ec) {
      if (!ec) expire(id, "no answer before the request's deadline");
    });
  }

  void expire(Id id, const std::string& why) {
    const auto it = in_flight_.find(id);
    if (it == in_flight_.end()) return;
    Request request = remove(it);
    const Fault fault = link_.fault(FaultStatus::Timeout, why);
    if (hooks_.expired) {
      hooks_.expired(id, std::move(request), fault);
    } else {
      request.fail(fault);
    }
    pump();
  }

  Request remove(typename std::map<Id, Entry>::iterator it) {
    if (it->second.timer) {
      it->second.timer->cancel();
    } else {
      link_.answered();
    }
    Request request = std::move(it->second.request);
    in_flight_.erase(it);
    return request;
  }

  boost::asio::io_context& io_;
  const Clock& clock_;
  TcpLink& link_;
  RequestQueueSettings settings_;
  Hooks hooks_;
  Id next_id_ = 1;
  std::map<Id, Entry> in_flight_;
  std::deque<std::pair<Id, Entry>> waiting_;
};

}  // namespace thermocell::drivers
