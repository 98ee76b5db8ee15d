#pragma once

#include <cstdint>
#include <optional>
#include <string>

// What the cell tells the plant: the daemon
// publishes its state and each job's result over MQTT to the plant's broker.
namespace thermocell::config {

struct MqttConfig {
  std::string host;  // the broker's IP address (a cell does not depend on DNS)
  std::uint16_t port = 1883;
  std::string client_id;     // empty: thermocell-CELL
  std::string topic_prefix;  // empty: thermocell/CELL; the topics are PREFIX/state and PREFIX/result
  int keepalive_s = 30;
};

struct PlantConfig {
  std::optional<MqttConfig> mqtt;  // absent: nothing is published
};

}  // namespace thermocell::config
