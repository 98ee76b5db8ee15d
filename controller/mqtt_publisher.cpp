#include "controller/mqtt_publisher.hpp"

#include <mosquitto.h>

#include <algorithm>
#include <chrono>
#include <utility>

#include "core/error.hpp"
#include "core/backoff.hpp"
#include "core/logging.hpp"

namespace thermocell::controller {
namespace {

constexpr int kQos = 1;

void init_library_once() {
  // Process-wide and not thread-safe itself; never cleaned up: other publishers
  // (a test's) may live until exit.
  static const int init = mosquitto_lib_init();
  static_cast<void>(init);
}

std::string error_text(int rc) { return mosquitto_strerror(rc); }

// A stop reason may quote a device's reply, and a garbled reply need not be UTF-8:
// replaced, as the operator socket does, never thrown on the loop.
std::string payload_of(const nlohmann::json& j) { return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace); }

}  // namespace

MqttPublisher::MqttPublisher(config::MqttConfig config, const std::string& cell_name) : config_(std::move(config)) {
  init_library_once();
  if (config_.client_id.empty()) config_.client_id = "thermocell-" + cell_name;
  if (config_.topic_prefix.empty()) config_.topic_prefix = "thermocell/" + cell_name;
  state_topic_ = config_.topic_prefix + "/state";
  result_topic_ = config_.topic_prefix + "/result";
  client_ = mosquitto_new(config_.client_id.c_str(), true, this);
  if (client_ == nullptr) throw Error("MQTT: cannot create the libmosquitto client");
  mosquitto_int_option(client_, MOSQ_OPT_PROTOCOL_VERSION, MQTT_PROTOCOL_V311);
  const std::string will = payload_of({{"cell", cell_name}, {"state", "offline"}, {"why", "connection lost"}});
  mosquitto_will_set(client_, state_topic_.c_str(), static_cast<int>(will.size()), will.data(), kQos, true);
  mosquitto_connect_callback_set(client_, &MqttPublisher::on_connect);
  mosquitto_disconnect_callback_set(client_, &MqttPublisher::on_disconnect);
  mosquitto_publish_callback_set(client_, &MqttPublisher::on_publish);
  mosquitto_reconnect_delay_set(client_, 1, 30, true);
  mosquitto_threaded_set(client_, true);
  thread_ = std::thread([this] { run(); });
  logging::get("plant")->info("MQTT: publishing to {}:{} as {} ({}, {})", config_.host, config_.port, config_.client_id,
                              state_topic_, result_topic_);
}

// libmosquitto's own thread (loop_start) gives up when the first connect fails:
// this one keeps trying, 1 s to 30 s apart, and runs the loop while connected
// (which reconnects by itself when an established link drops).
void MqttPublisher::run() {
  Backoff delay(std::chrono::seconds(1), std::chrono::seconds(30));
  for (;;) {
    {
      const std::lock_guard lock(mutex_);
      if (stopping_) return;
    }
    const int rc = mosquitto_connect(client_, config_.host.c_str(), config_.port, config_.keepalive_s);
    if (rc == MOSQ_ERR_SUCCESS) {
      delay.reset();
      {
        const std::lock_guard lock(mutex_);
        if (stopping_) break;  // connected while the destructor disconnected
      }
      mosquitto_loop_forever(client_, 1000, 1);  // until disconnect() or a fatal error
      continue;
    }
    std::unique_lock lock(mutex_);
    stats_.last_error = "connect to " + config_.host + ":" + std::to_string(config_.port) + ": " + error_text(rc);
    wake_.wait_for(lock, delay.next(), [&] { return stopping_; });
  }
  mosquitto_disconnect(client_);
}

MqttPublisher::~MqttPublisher() {
  {
    std::unique_lock lock(mutex_);
    Message offline{state_topic_, payload_of({{"state", "offline"}, {"why", "the daemon stopped"}}), true};
    state_ = offline;
    send_locked(*state_);
    if (stats_.connected) {
      acknowledged_.wait_for(lock, std::chrono::seconds(1), [&] { return state_->mid < 0; });
    }
  }
  {
    const std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  mosquitto_disconnect(client_);
  thread_.join();
  mosquitto_destroy(client_);
}

void MqttPublisher::send_locked(Message& m) {
  if (!stats_.connected) return;  // sent on connect
  int mid = -1;
  const int rc = mosquitto_publish(client_, &mid, m.topic.c_str(), static_cast<int>(m.payload.size()), m.payload.data(),
                                   kQos, m.retain);
  if (rc == MOSQ_ERR_SUCCESS) {
    m.mid = mid;
    ++stats_.sent;
  } else {
    stats_.last_error = "publish " + m.topic + ": " + error_text(rc);
  }
}

void MqttPublisher::publish_state(const nlohmann::json& state) {
  const std::lock_guard lock(mutex_);
  state_ = Message{state_topic_, payload_of(state), true};
  send_locked(*state_);
}

void MqttPublisher::publish_result(const nlohmann::json& result) {
  const std::lock_guard lock(mutex_);
  if (results_.size() == kMaxPendingResults) {
    ++stats_.dropped;
    logging::get("plant")->error("MQTT: {} results not acknowledged; the oldest is dropped (job {})", kMaxPendingResults,
                                 nlohmann::json::parse(results_.front().payload, nullptr, false).value("job", "?"));
    results_.pop_front();
  }
  results_.push_back(Message{result_topic_, payload_of(result), false});
  send_locked(results_.back());
}

void MqttPublisher::on_connect(mosquitto*, void* self, int rc) {
  auto& p = *static_cast<MqttPublisher*>(self);
  const std::lock_guard lock(p.mutex_);
  if (rc != 0) {
    p.stats_.last_error = std::string("the broker refused the connection: ") + mosquitto_connack_string(rc);
    logging::get("plant")->error("MQTT: {}", p.stats_.last_error);
    return;
  }
  p.stats_.connected = true;
  ++p.stats_.connects;
  logging::get("plant")->info("MQTT: connected to {}:{}", p.config_.host, p.config_.port);
  // A clean session: whatever was in flight when the link went is sent again.
  if (p.state_) p.send_locked(*p.state_);
  for (Message& m : p.results_) p.send_locked(m);
}

void MqttPublisher::on_disconnect(mosquitto*, void* self, int rc) {
  auto& p = *static_cast<MqttPublisher*>(self);
  const std::lock_guard lock(p.mutex_);
  p.stats_.connected = false;
  if (p.state_) p.state_->mid = -1;
  for (Message& m : p.results_) m.mid = -1;
  if (rc != 0) {
    p.stats_.last_error = "link to " + p.config_.host + ":" + std::to_string(p.config_.port) + " lost: " + error_text(rc);
    logging::get("plant")->warn("MQTT: {}; reconnecting", p.stats_.last_error);
  }
}

void MqttPublisher::on_publish(mosquitto*, void* self, int mid) {
  auto& p = *static_cast<MqttPublisher*>(self);
  const std::lock_guard lock(p.mutex_);
  ++p.stats_.acknowledged;
  if (p.state_ && p.state_->mid == mid) p.state_->mid = -1;
  std::erase_if(p.results_, [mid](const Message& m) { return m.mid == mid; });
  p.acknowledged_.notify_all();
}

MqttStatistics MqttPublisher::statistics() const {
  const std::lock_guard lock(mutex_);
  return stats_;
}

nlohmann::json MqttPublisher::status() const {
  const std::lock_guard lock(mutex_);
  const MqttStatistics& s = stats_;
  nlohmann::json out = {{"broker", config_.host + ":" + std::to_string(config_.port)},
                        {"client_id", config_.client_id},
                        {"state_topic", state_topic_},
                        {"result_topic", result_topic_},
                        {"connected", s.connected},
                        {"connects", s.connects},
                        {"sent", s.sent},
                        {"acknowledged", s.acknowledged},
                        {"results_pending", results_.size()},
                        {"results_dropped", s.dropped}};
  if (!s.last_error.empty()) out["last_error"] = s.last_error;
  return out;
}

}  // namespace thermocell::controller
