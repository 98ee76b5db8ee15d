# The runtime basics every layer shares: the error root and typed faults, the
# injected clock and its Asio binding, the named loggers, endpoints, listening and
# the one accept loop. Depends on nothing of ours.
add_library(thermocell_core STATIC
  error.cpp
  durable_file.cpp
  fault.cpp
  clock.cpp
  asio_clock.cpp
  endpoint.cpp
  acceptor.cpp
  backoff.cpp
  logging.cpp)
thermocell_target_defaults(thermocell_core)
target_link_libraries(thermocell_core PUBLIC spdlog::spdlog Boost::headers Threads::Threads)
