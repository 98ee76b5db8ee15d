#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "config/plant.hpp"

struct mosquitto;

// The cell's state and its jobs' results to the plant's MQTT broker (libmosquitto,
// MQTT 3.1.1, QoS 1). Topics (README "Results to the plant"):
//   PREFIX/state   retained: the last PackML state, job, field and stop reason; the
//                  broker's last will sets {"state": "offline"} if the daemon dies
//   PREFIX/result  one message per completed job: defects with their locations and
//                  the report's path
// A thread of its own connects, reconnects (1 s to 30 s apart) and sends; no
// call here waits for the broker, so a broker that is down or slow never stalls
// the cell. Results not yet acknowledged are kept (at most kMaxPendingResults, the
// oldest dropped and counted beyond) and sent again after a reconnect, as is the
// last state: at least once, so a subscriber may see a result twice (same job id).
namespace thermocell::controller {

struct MqttStatistics {
  bool connected = false;
  std::uint64_t connects = 0;
  std::uint64_t sent = 0;          // publish calls that reached libmosquitto's queue
  std::uint64_t acknowledged = 0;  // PUBACKs
  std::uint64_t dropped = 0;       // results given up beyond kMaxPendingResults
  std::string last_error;
};

class MqttPublisher {
 public:
  static constexpr std::size_t kMaxPendingResults = 100;

  // `cell_name` fills the client id and topic prefix the configuration leaves
  // empty. Starts connecting in the background; throws Error only when
  // libmosquitto cannot be set up at all.
  MqttPublisher(config::MqttConfig config, const std::string& cell_name);
  // Publishes {"state": "offline"} (retained), waits up to 1 s for it to be
  // acknowledged, then disconnects.
  ~MqttPublisher();
  MqttPublisher(const MqttPublisher&) = delete;
  MqttPublisher& operator=(const MqttPublisher&) = delete;

  void publish_state(const nlohmann::json& state);
  void publish_result(const nlohmann::json& result);

  const std::string& state_topic() const { return state_topic_; }
  const std::string& result_topic() const { return result_topic_; }
  MqttStatistics statistics() const;
  nlohmann::json status() const;  // for the daemon's status: broker, topics, statistics

 private:
  struct Message {
    std::string topic;
    std::string payload;
    bool retain = false;
    int mid = -1;  // libmosquitto's message id while sent and not yet acknowledged
  };
  static void on_connect(mosquitto* client, void* self, int rc);
  static void on_disconnect(mosquitto* client, void* self, int rc);
  static void on_publish(mosquitto* client, void* self, int mid);
  void run();  // the connection thread
  // With mutex_ held: hands the message to libmosquitto if connected.
  void send_locked(Message& m);

  config::MqttConfig config_;
  std::string state_topic_;
  std::string result_topic_;
  mosquitto* client_ = nullptr;
  mutable std::mutex mutex_;
  std::condition_variable acknowledged_;
  std::condition_variable wake_;  // the connection thread's wait between attempts
  bool stopping_ = false;
  std::thread thread_;
  std::optional<Message> state_;  // the last one, sent again on every connect
  std::deque<Message> results_;   // not yet acknowledged
  MqttStatistics stats_;
};

}  // namespace thermocell::controller
