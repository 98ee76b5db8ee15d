#pragma once

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/post.hpp>

#include <future>
#include <thread>

#include "drivers/device.hpp"

namespace thermocell::test {

// A driver's event loop on its own thread, as in the daemon; calls are posted to it.
class EventLoop {
 public:
  EventLoop() : work_(boost::asio::make_work_guard(io_)), thread_([this] { io_.run(); }) {}
  ~EventLoop() { stop(); }
  EventLoop(const EventLoop&) = delete;
  EventLoop& operator=(const EventLoop&) = delete;

  boost::asio::io_context& io() { return io_; }
  // Posts `call(done)` to the loop and waits for its completion.
  template <class T, class Call>
  drivers::Result<T> call(Call&& call) {
    std::promise<drivers::Result<T>> promise;
    boost::asio::post(io_, [&] { call([&](drivers::Result<T> r) { promise.set_value(std::move(r)); }); });
    return promise.get_future().get();
  }
  // Runs `f` on the loop and waits for it.
  template <class F>
  void run(F&& f) {
    std::promise<void> done;
    boost::asio::post(io_, [&] {
      f();
      done.set_value();
    });
    done.get_future().get();
  }
  // `f()` on the loop, its value here: what a driver keeps is read on its own
  // thread, as the daemon reads it (ThreadSanitizer sees any other read as a race).
  template <class F>
  auto get(F&& f) {
    std::promise<decltype(f())> value;
    boost::asio::post(io_, [&] { value.set_value(f()); });
    return value.get_future().get();
  }
  // Drivers are destroyed only after their loop has stopped (as in the daemon).
  void stop() {
    work_.reset();
    io_.stop();
    if (thread_.joinable()) thread_.join();
  }

 private:
  boost::asio::io_context io_;
  boost::asio::executor_work_guard<boost::asio::io_context::executor_type> work_;
  std::thread thread_;
};

}  // namespace thermocell::test
