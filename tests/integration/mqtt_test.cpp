// The plant's MQTT link (controller/mqtt_publisher.hpp) against Debian's mosquitto
// broker on loopback: what a subscriber of the plant receives, with the broker
// down at the start, killed and started again.
#include <catch2/catch.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <memory>

#include "controller/mqtt_publisher.hpp"
#include "tests/support/eventually.hpp"
#include "tests/support/free_port.hpp"
#include "tests/support/mqtt_broker.hpp"

using namespace thermocell;
using namespace std::chrono_literals;
using test::eventually;

TEST_CASE("MQTT: the last state retained, each result delivered, through a broker that is down, killed and back", "[mqtt]") {
  const int port = test::free_tcp_port();
  config::MqttConfig c;
  c.host = "127.0.0.1";
  c.port = static_cast<std::uint16_t>(port);
  c.keepalive_s = 5;
  auto publisher = std::make_unique<controller::MqttPublisher>(c, "test-cell");
  CHECK(publisher->state_topic() == "thermocell/test-cell/state");
  CHECK(publisher->result_topic() == "thermocell/test-cell/result");

  // No broker yet: nothing waits for one, nothing is lost.
  publisher->publish_state({{"state", "Idle"}});
  publisher->publish_result({{"job", "J1"}, {"defect_count", 2}});
  CHECK_FALSE(publisher->statistics().connected);

  test::MqttBroker broker(port);
  test::MqttRecorder early(port, "thermocell/test-cell/#");
  const bool connected = eventually([&] { return publisher->statistics().connected; }, 10s);
  INFO(publisher->status().dump());
  REQUIRE(connected);
  REQUIRE(eventually([&] { return !early.on(publisher->result_topic()).empty(); }, 5s));
  CHECK(early.on(publisher->result_topic()).front().payload["job"] == "J1");
  REQUIRE(eventually([&] { return publisher->status()["results_pending"] == 0; }, 5s));
  {
    // A subscriber that comes later finds the state retained.
    test::MqttRecorder late(port, "thermocell/test-cell/state");
    REQUIRE(eventually([&] { return !late.messages().empty(); }, 5s));
    CHECK(late.messages().back().payload["state"] == "Idle");
    CHECK(late.messages().back().retained);
  }

  // A stop reason quoting a garbled device reply, not UTF-8: sent, the bytes replaced.
  REQUIRE_NOTHROW(publisher->publish_state({{"state", "Aborted"}, {"stop_reason", std::string("projector: '\xff\xfe'")}}));
  {
    test::MqttRecorder late(port, "thermocell/test-cell/state");
    REQUIRE(eventually([&] { return !late.messages().empty() && late.messages().back().payload.value("state", "") == "Aborted"; }, 5s));
    CHECK_THAT(late.messages().back().payload["stop_reason"].get<std::string>(), Catch::Contains("\xEF\xBF\xBD"));
  }

  // The broker dies; the cell goes on publishing; the broker comes back empty.
  broker.stop();
  REQUIRE(eventually([&] { return !publisher->statistics().connected; }, 15s));
  publisher->publish_state({{"state", "Execute"}});
  publisher->publish_result({{"job", "J2"}, {"defect_count", 0}});
  CHECK(publisher->status()["results_pending"] == 1);
  broker.start();
  test::MqttRecorder again(port, "thermocell/test-cell/#");
  REQUIRE(eventually([&] { return publisher->statistics().connects == 2; }, 40s));
  REQUIRE(eventually([&] { return !again.on(publisher->result_topic()).empty(); }, 5s));
  CHECK(again.on(publisher->result_topic()).front().payload["job"] == "J2");
  {
    test::MqttRecorder late(port, "thermocell/test-cell/state");
    REQUIRE(eventually([&] { return !late.messages().empty(); }, 5s));
    CHECK(late.messages().back().payload["state"] == "Execute");
  }
  CHECK(publisher->statistics().dropped == 0);

  // Stopping says so, retained.
  publisher.reset();
  test::MqttRecorder after(port, "thermocell/test-cell/state");
  REQUIRE(eventually([&] { return !after.messages().empty(); }, 5s));
  CHECK(after.messages().back().payload["state"] == "offline");
}

// The broker's last will: a daemon that dies without a goodbye (its socket closed
// by the kernel, as kill -9 leaves it) is reported offline, retained.
TEST_CASE("MQTT: a publisher that dies without a goodbye is reported offline by its last will", "[mqtt]") {
  const int port = test::free_tcp_port();
  test::MqttBroker broker(port);
  config::MqttConfig c;
  c.host = "127.0.0.1";
  c.port = static_cast<std::uint16_t>(port);
  const pid_t child = ::fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    // Connected and then gone: no destructor runs, nothing says goodbye.
    controller::MqttPublisher dying(c, "will-cell");
    const bool connected = eventually([&] { return dying.statistics().connected; }, 5s);
    _exit(connected ? 0 : 1);
  }
  int status = 0;
  REQUIRE(::waitpid(child, &status, 0) == child);
  REQUIRE(WIFEXITED(status));
  REQUIRE(WEXITSTATUS(status) == 0);
  test::MqttRecorder plant(port, "thermocell/will-cell/state");
  REQUIRE(eventually([&] { return !plant.messages().empty(); }, 5s));
  CHECK(plant.messages().back().retained);
  CHECK(plant.messages().back().payload["state"] == "offline");
  CHECK(plant.messages().back().payload["why"] == "connection lost");
}
