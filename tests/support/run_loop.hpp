#pragma once

#include <boost/asio/io_context.hpp>

#include <chrono>

// Runs an event loop on the test's own thread, for tests of code that lives on
// one loop (the link, the acceptor, the request queue).
namespace thermocell::test {

// Until `done` holds or 3 s pass; returns `done()`.
template <class Pred>
bool run_until(boost::asio::io_context& io, Pred done) {
  const auto limit = std::chrono::steady_clock::now() + std::chrono::seconds(3);
  while (!done() && std::chrono::steady_clock::now() < limit) {
    io.restart();
    io.run_for(std::chrono::milliseconds(5));
  }
  return done();
}

inline void run_for(boost::asio::io_context& io, std::chrono::milliseconds d) {
  io.restart();
  io.run_for(d);
}

}  // namespace thermocell::test
