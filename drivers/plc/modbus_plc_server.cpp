#include "drivers/plc/modbus_plc_server.hpp"

#include <modbus.h>

#include <algorithm>
#include <boost/asio/ip/address.hpp>

#include "core/logging.hpp"
#include "protocols/plc_registers.hpp"

namespace thermocell::drivers {
namespace {

modbus_t* ctx(void* p) { return static_cast<modbus_t*>(p); }
modbus_mapping_t* table(void* p) { return static_cast<modbus_mapping_t*>(p); }

bool known_command(PackMlCommand c) {
  return (static_cast<std::uint16_t>(c) >= 1 && static_cast<std::uint16_t>(c) <= 9) || c == PackMlCommand::Resume;
}

}  // namespace

ModbusPlcServer::ModbusPlcServer(boost::asio::io_context& io, config::PlcConfig config, const Clock& clock)
    : io_(io),
      config_((config.check(), std::move(config))),
      clock_(clock),
      acceptor_(io, {"plc", "Modbus server " + config_.listen.to_string(), config_.allowed_clients, kMaxSessions}),
      heartbeat_(std::chrono::milliseconds(config_.heartbeat_timeout_ms)),
      heartbeat_timer_(io) {
  modbus_ = modbus_new_tcp(config_.listen.host.c_str(), config_.listen.port);
  mapping_ = modbus_mapping_new_start_address(0, 0, 0, 0, 0, plc::kStatusBlockStart + plc::kStatusBlockSize, 0, 0);
  if (modbus_ == nullptr || mapping_ == nullptr) {
    throw FaultException({FaultSource::Plc, FaultStatus::ConfigurationError, "cannot create the Modbus server context"});
  }
  modbus_set_slave(ctx(modbus_), config_.unit_id);
  write_status();
}

ModbusPlcServer::~ModbusPlcServer() {
  if (modbus_ != nullptr) {
    modbus_set_socket(ctx(modbus_), -1);
    modbus_free(ctx(modbus_));
  }
  if (mapping_ != nullptr) modbus_mapping_free(table(mapping_));
}

void ModbusPlcServer::on_configure(Deadline, Completion<> done) {
  // A deep backlog: a storm of connections reset at once must not crowd out the PLC.
  const boost::system::error_code ec = listen_on(acceptor_.listener(), config_.listen, boost::asio::socket_base::max_listen_connections);
  if (ec) {
    return done(Fault{FaultSource::Plc, FaultStatus::ConfigurationError,
                      "cannot listen on " + config_.listen.to_string() + ": " + ec.message()});
  }
  bound_port_ = acceptor_.listener().local_endpoint().port();
  logging::get("plc")->info("Modbus TCP server for the PLC on {}:{}", config_.listen.host, bound_port_);
  acceptor_.start({.peer =
                       [this](boost::asio::ip::tcp::socket socket) {
                         boost::system::error_code ignored;
                         socket.non_blocking(true, ignored);  // a reply to a peer that does not read fails, never waits
                         sessions_.emplace_back(std::move(socket));
                         wait(std::prev(sessions_.end()));
                       },
                   .sessions = [this] { return sessions_.size(); },
                   .busy = nullptr});
  acceptor_.sweep_every(std::chrono::milliseconds(500), [this] { sweep_sessions(); });
  done(Done{});
}

void ModbusPlcServer::wait(std::list<Session>::iterator session) {
  session->socket.async_wait(boost::asio::socket_base::wait_read, [this, session](const boost::system::error_code& ec) {
    if (ec) return;
    handle(session);
  });
}

void ModbusPlcServer::handle(std::list<Session>::iterator session) {
  char bytes[512];
  boost::system::error_code ec;
  const std::size_t n = session->socket.read_some(boost::asio::buffer(bytes), ec);
  if (ec == boost::asio::error::would_block || ec == boost::asio::error::try_again) return wait(session);
  if (ec) return close_session(session, ec == boost::asio::error::eof ? "closed by the peer" : ec.message());
  session->last_bytes = std::chrono::steady_clock::now();
  const modbus::AduFramer::Out out = session->framer.feed(std::string_view(bytes, n));
  for (const modbus::Adu& request : out.adus) {
    if (!serve(*session, request)) return close_session(session, "a reply could not be sent");
  }
  if (!out.error.empty()) return close_session(session, out.error);
  if (session->framer.buffered() == 0) {
    session->partial_since.reset();
  } else if (!session->partial_since) {
    session->partial_since = session->last_bytes;
  }
  wait(session);
}

void ModbusPlcServer::close_session(std::list<Session>::iterator session, const std::string& why) {
  boost::system::error_code ec;
  const auto peer = session->socket.remote_endpoint(ec);
  acceptor_.session_ended(ec ? std::string("a peer") : peer.address().to_string(), why);
  session->socket.close(ec);
  sessions_.erase(session);
}

void ModbusPlcServer::sweep_sessions() {
  const auto now = std::chrono::steady_clock::now();
  for (auto it = sessions_.begin(); it != sessions_.end();) {
    const auto session = it++;
    if (session->partial_since && now - *session->partial_since > kPartialRequestTimeout) {
      close_session(session, "a request left incomplete for more than 2 s");
    } else if (now - session->last_bytes > kIdleTimeout) {
      close_session(session, "nothing received for 60 s");
    }
  }
}

// What a request must hold: plc::check_request.
bool ModbusPlcServer::serve(Session& session, const modbus::Adu& request) {
  // Modbus Messaging on TCP/IP V1.0b 4.4.2: a device reached directly takes 0xFF
  // (what libmodbus clients send) or 0; another unit id is meant for a device
  // behind a gateway, and is not answered.
  if (request.unit != config_.unit_id && request.unit != 0xFF && request.unit != 0) return true;
  std::uint8_t query[MODBUS_TCP_MAX_ADU_LENGTH] = {};
  const std::string adu = modbus::encode_adu(request);
  std::copy(adu.begin(), adu.end(), query);
  const int length = static_cast<int>(adu.size());
  modbus_set_socket(ctx(modbus_), session.socket.native_handle());
  const plc::RequestVerdict verdict = plc::check_request(request.pdu);
  int sent = 0;
  if (verdict.exception != 0) {
    sent = modbus_reply_exception(ctx(modbus_), query, static_cast<unsigned>(verdict.exception));
  } else {
    if (verdict.write) {
      // Apply the write and run the command before answering, so that the reply
      // already finds the acknowledgement in the status block; modbus_reply then
      // writes the same values again.
      std::copy(verdict.values.begin(), verdict.values.end(), table(mapping_)->tab_registers + verdict.address);
      after_write();
    }
    sent = modbus_reply(ctx(modbus_), query, length, table(mapping_));
  }
  return sent >= 0;
}

void ModbusPlcServer::after_write() {
  std::array<std::uint16_t, plc::kCommandBlockSize> words{};
  std::copy_n(table(mapping_)->tab_registers + plc::kCommandBlockStart, words.size(), words.begin());
  const plc::CommandBlock block = plc::decode_command_block(words);
  if (block.plc_heartbeat != last_heartbeat_) {
    last_heartbeat_ = block.plc_heartbeat;
    heartbeat_.beat(clock_.now());
    if (heartbeat_stale_) logging::get("plc")->info("the PLC heartbeat moves again");
    heartbeat_stale_ = false;
  }
  if (block.command == PackMlCommand::None || (have_sequence_ && block.sequence == last_sequence_)) return;
  have_sequence_ = true;
  last_sequence_ = block.sequence;
  CommandResult result = CommandResult::Unknown;
  if (known_command(block.command)) {
    result = on_command_ ? on_command_({block.command, block.sequence, block.plan_number}) : CommandResult::InvalidInState;
  }
  logging::get("plc")->info("PLC command {} (sequence {}): {}", to_string(block.command), block.sequence, plc::to_string(result));
  status_.acknowledged_sequence = block.sequence;
  status_.command_result = result;
  write_status();
}

void ModbusPlcServer::publish(const CellStatus& status) {
  // The heartbeat and the command acknowledgement are the server's own.
  const std::uint16_t beat = status_.heartbeat;
  const std::uint16_t ack = status_.acknowledged_sequence;
  const CommandResult result = status_.command_result;
  status_ = status;
  status_.heartbeat = static_cast<std::uint16_t>(beat + 1);
  status_.acknowledged_sequence = ack;
  status_.command_result = result;
  write_status();
}

void ModbusPlcServer::write_status() {
  const auto words = plc::encode_status_block(status_);
  std::copy(words.begin(), words.end(), table(mapping_)->tab_registers + plc::kStatusBlockStart);
}

Interlocks ModbusPlcServer::interlocks() const {
  const std::uint16_t bits = table(mapping_)->tab_registers[plc::kCommandBlockStart + 5];
  return {(bits & 0x1) != 0, (bits & 0x2) != 0};
}

void ModbusPlcServer::on_activate(Deadline, Completion<> done) {
  watching_ = true;
  heartbeat_.start(clock_.now());
  watch_heartbeat();
  done(Done{});
}

void ModbusPlcServer::watch_heartbeat() {
  heartbeat_timer_.expires_after(std::chrono::milliseconds(std::max(10, config_.heartbeat_timeout_ms / 4)));
  heartbeat_timer_.async_wait([this](const boost::system::error_code& ec) {
    if (ec || !watching_) return;
    if (const auto stale = heartbeat_.check(clock_.now())) {
      const Fault e{FaultSource::Plc, FaultStatus::Timeout,
                    "the PLC heartbeat (register 0) has not changed for " +
                        std::to_string(std::chrono::duration_cast<std::chrono::milliseconds>(*stale).count()) + " ms"};
      heartbeat_stale_ = true;
      report_fault(e);
    }
    watch_heartbeat();
  });
}

void HeartbeatWatch::start(Clock::time_point now) {
  changed_at_ = last_check_ = now;
  passed_over_ = false;
}

std::optional<Clock::duration> HeartbeatWatch::check(Clock::time_point now) {
  const bool held_up = now - last_check_ > timeout_ / 2;
  last_check_ = now;
  const Clock::duration age = now - changed_at_;
  if (age <= timeout_) {
    passed_over_ = false;
    return std::nullopt;
  }
  if (held_up && !passed_over_) {
    passed_over_ = true;
    return std::nullopt;
  }
  passed_over_ = false;
  changed_at_ = now;  // one report per stale period
  return age;
}

void ModbusPlcServer::on_deactivate(Deadline, Completion<> done) {
  watching_ = false;
  heartbeat_timer_.cancel();
  done(Done{});
}

void ModbusPlcServer::on_make_safe(Deadline, Completion<> done) { done(Done{}); }

}  // namespace thermocell::drivers
