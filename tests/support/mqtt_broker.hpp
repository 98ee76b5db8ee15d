#pragma once

#include <catch2/catch.hpp>

#include <mosquitto.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "tests/support/eventually.hpp"
#include "tests/support/temp_dir.hpp"

// Debian's mosquitto broker on loopback, started by the test (the plant's broker in
// the tests of what the daemon publishes), and a subscriber that records every
// message it receives.
namespace thermocell::test {

inline const char* mosquitto_binary() { return "/usr/sbin/mosquitto"; }

class MqttBroker {
 public:
  explicit MqttBroker(int port) : port_(port) { start(); }
  ~MqttBroker() { stop(); }
  MqttBroker(const MqttBroker&) = delete;
  MqttBroker& operator=(const MqttBroker&) = delete;

  int port() const { return port_; }
  void start() {
    const auto conf = dir_.write("mosquitto.conf", "listener " + std::to_string(port_) +
                                                       " 127.0.0.1\nallow_anonymous true\npersistence false\n");
    pid_ = ::fork();
    REQUIRE(pid_ >= 0);
    if (pid_ == 0) {
      // Its log into the test's folder, not into the test's output.
      const int log = ::open((dir_.path() / "mosquitto.log").c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      if (log >= 0) {
        ::dup2(log, STDOUT_FILENO);
        ::dup2(log, STDERR_FILENO);
      }
      ::execl(mosquitto_binary(), mosquitto_binary(), "-c", conf.c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
    // Up when a client connects.
    REQUIRE(eventually([&] { return accepts(); }, std::chrono::milliseconds(5000)));
  }
  void stop() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGKILL);  // as a broker that crashes: no goodbye to its clients
    ::waitpid(pid_, nullptr, 0);
    pid_ = -1;
  }

 private:
  bool accepts() const {
    mosquitto* probe = mosquitto_new(nullptr, true, nullptr);
    const bool ok = mosquitto_connect(probe, "127.0.0.1", port_, 5) == MOSQ_ERR_SUCCESS;
    if (ok) mosquitto_disconnect(probe);
    mosquitto_destroy(probe);
    return ok;
  }
  int port_;
  pid_t pid_ = -1;
  TempDir dir_;
};

class MqttRecorder {
 public:
  struct Message {
    std::string topic;
    nlohmann::json payload;  // discarded when not JSON
    bool retained = false;
  };
  MqttRecorder(int port, const std::string& topic_filter) {
    mosquitto_lib_init();
    client_ = mosquitto_new(nullptr, true, this);
    mosquitto_message_callback_set(client_, [](mosquitto*, void* self, const mosquitto_message* m) {
      auto& r = *static_cast<MqttRecorder*>(self);
      const std::string text(static_cast<const char*>(m->payload), static_cast<std::size_t>(m->payloadlen));
      const std::lock_guard lock(r.mutex_);
      r.messages_.push_back({m->topic, nlohmann::json::parse(text, nullptr, false), m->retain});
    });
    REQUIRE(mosquitto_connect(client_, "127.0.0.1", port, 10) == MOSQ_ERR_SUCCESS);
    REQUIRE(mosquitto_subscribe(client_, nullptr, topic_filter.c_str(), 1) == MOSQ_ERR_SUCCESS);
    REQUIRE(mosquitto_loop_start(client_) == MOSQ_ERR_SUCCESS);
  }
  ~MqttRecorder() {
    mosquitto_disconnect(client_);
    mosquitto_loop_stop(client_, true);
    mosquitto_destroy(client_);
  }
  MqttRecorder(const MqttRecorder&) = delete;
  MqttRecorder& operator=(const MqttRecorder&) = delete;

  std::vector<Message> messages() const {
    const std::lock_guard lock(mutex_);
    return messages_;
  }
  std::vector<Message> on(const std::string& topic) const {
    std::vector<Message> out;
    for (const Message& m : messages()) {
      if (m.topic == topic) out.push_back(m);
    }
    return out;
  }

 private:
  mosquitto* client_ = nullptr;
  mutable std::mutex mutex_;
  std::vector<Message> messages_;
};

}  // namespace thermocell::test
