#include "config/keys.hpp"

#include <boost/asio/ip/address.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <numbers>

#include "config/load.hpp"
#include "reconstruction/model/thermal.hpp"

namespace thermocell::config {
namespace fs = std::filesystem;

namespace {

constexpr std::int64_t kMaxTimeoutMs = 600'000;
// ARCHITECTURE.md "The cell": lock-in at 0.01-1 Hz.
constexpr double kMinLockInHz = 0.01;
constexpr double kMaxLockInHz = 1.0;
// Fewer frames per period make the lock-in sums too coarse.
constexpr double kMinFramesPerPeriod = 10;

template <class S>
Key<S> format_key(std::string expected) {
  return custom<S>(
      "format", {{}, "required", "`" + expected + "`", "the kind of file; one kind cannot be loaded as another"},
      [expected](MapReader& map, std::string_view leaf, S&) {
        const std::string format = map.text(leaf);
        if (format != expected) {
          map.fail(leaf, "expected '" + expected + "', got '" + format + "' (is this the right kind of file?)");
        }
      },
      {}, Need::Required);
}

template <class S>
Key<S> mode_key() {
  return choice<S, DeviceMode>("mode", &S::mode, DeviceMode::Hardware,
                               "`simulated`: the daemon starts the device's simulator on loopback and talks to it with "
                               "the real driver and protocol; simulated devices must use loopback addresses",
                               Need::Required);
}

// An IP address; a simulated device's must be on loopback.
std::string device_address(MapReader& map, std::string_view leaf, DeviceMode mode) {
  std::string host = map.text(leaf);
  boost::system::error_code ec;
  const auto address = boost::asio::ip::make_address(host, ec);
  if (ec) map.fail(leaf, "expected an IP address, got '" + host + "'");
  if (mode == DeviceMode::Simulated && !address.is_loopback()) {
    map.fail(leaf, "a simulated device must be on loopback (127.0.0.0/8 or ::1), got '" + host + "'");
  }
  return host;
}

std::string ok() {
  return {};
}

bool is_ip_address(const std::string& text) {
  boost::system::error_code ec;
  boost::asio::ip::make_address(text, ec);
  return !ec;
}

// An endpoint as `host` and `port` keys; a simulated device must be on loopback.
template <class S>
void add_endpoint(KeyTable<S>& table, const std::string& prefix, Endpoint S::*member, std::string meaning) {
  table.push_back(custom<S>(
      prefix + "host", {{}, "required", "IP address", std::move(meaning)},
      [member](MapReader& map, std::string_view leaf, S& s) {
        (s.*member).host = device_address(map, leaf, s.mode);
      },
      [member](const S& s) { return YAML::Node((s.*member).host); }, Need::Required)
      .must([member](const S& s) { return is_ip_address((s.*member).host) ? ok() : "'" + (s.*member).host + "' is not an IP address"; }));
  table.push_back(custom<S>(
      prefix + "port", {{}, "required", "[1, 65535]", ""},
      [member](MapReader& map, std::string_view leaf, S& s) {
        (s.*member).port = static_cast<std::uint16_t>(map.integer(leaf, 1, 65535));
      },
      [member](const S& s) { return YAML::Node((s.*member).port); }, Need::Required));
}

}  // namespace

// ---- The cell ------------------------------------------------------------------

const KeyTable<RobotLinkConfig>& robot_keys() {
  using R = RobotLinkConfig;
  static const KeyTable<R> table = [] {
    KeyTable<R> t;
    t.push_back(mode_key<R>());
    t.push_back(choice<R, R::EkiRole>("eki.role", &R::eki_role, R::EkiRole::Server,
                                      "`client`: thermocell connects to the KRC's EKI server socket; `server`: the KRC "
                                      "connects to us"));
    add_endpoint(t, "eki.", &R::eki, "EKI endpoint (robot side 54600-54615)");
    t.push_back(custom<R>(
                    "address", {{}, "eki.host in the client role", "IP address",
                                "the KRC's address: the only sender RSI answers and, in the EKI server role, the only "
                                "peer accepted; others are refused, counted and logged. Required in the server role"},
                    [](MapReader& map, std::string_view leaf, R& r) {
                      if (map.has(leaf)) r.address = device_address(map, leaf, r.mode);
                    },
                    [](const R& r) { return YAML::Node(robot_address(r)); }, Need::Optional)
                    .must([](const R& r) {
                      return r.eki_role == R::EkiRole::Server && r.address.empty()
                                 ? "required in the EKI server role: the KRC's IP address, the only peer accepted"
                                 : ok();
                    }));
    t.push_back(
        integer("eki.connect_timeout_ms", &R::eki_connect_timeout_ms, 10, kMaxTimeoutMs, "a connection attempt"));
    t.push_back(integer("eki.heartbeat_ms", &R::eki_heartbeat_ms, 10, kMaxTimeoutMs, "status request interval"));
    t.push_back(
        integer("eki.max_in_flight", &R::eki_max_in_flight, 1, 16, "commands sent before the first is answered"));
    t.push_back(real("eki.move_deadline_margin_s", &R::move_deadline_margin_s, 0, 600,
                     "added to distance / speed for a move's deadline"));
    t.push_back(real("eki.speed_at_100pct_mm_s", &R::speed_at_100pct_mm_s, 1, 10000,
                     "the robot's speed at 100 % velocity, for move deadlines only"));
    t.push_back(real("eki.rotation_at_100pct_deg_s", &R::rotation_at_100pct_deg_s, 1, 1000,
                     "the robot's rotation speed at 100 % velocity, for move deadlines only"));
    add_endpoint(t, "rsi.", &R::rsi, "where thermocell listens for the robot's RSI packets");
    t.push_back(integer("rsi.cycle_ms", &R::rsi_cycle_ms, 4, 12, "4 (IPO_FAST) or 12 (IPO)").must([](const R& r) {
      return r.rsi_cycle_ms == 4 || r.rsi_cycle_ms == 12
                 ? ok()
                 : "expected 4 (IPO_FAST) or 12 (IPO), got " + std::to_string(r.rsi_cycle_ms);
    }));
    t.push_back(text("rsi.sensor_type", &R::rsi_sensor_type,
                     "must match the `Type` of the robot's RSI configuration (`SENTYPE` in `drivers/kuka/krc`)",
                     Need::Optional)
                    .must([](const R& r) {
                      return r.rsi_sensor_type.empty() || r.rsi_sensor_type.size() > 31 ||
                                     r.rsi_sensor_type.find_first_of("\"<>&' ") != std::string::npos
                                 ? "expected 1-31 characters without quotes, spaces or markup"
                                 : ok();
                    }));
    t.push_back(real("rsi.max_correction_mm", &R::rsi_max_correction_mm, 0, R::kPosCorrLimitMm,
                     "largest RKorr translation thermocell sends per cycle; the limit is the POSCORR limit of the "
                     "robot-side package. Corrections are zero unless asked for"));
    t.push_back(real("rsi.max_correction_deg", &R::rsi_max_correction_deg, 0, R::kPosCorrLimitDeg,
                     "largest RKorr rotation per cycle"));
    t.push_back(integer("rsi.late_reply_us", &R::rsi_late_reply_us, 50, 12'000,
                        "an answer sent later than this after its packet arrived counts as late")
                    .must([](const R& r) {
                      return r.rsi_late_reply_us <= r.rsi_cycle_ms * 1000
                                 ? ok()
                                 : "must not exceed the RSI cycle (" + std::to_string(r.rsi_cycle_ms * 1000) + " us)";
                    }));
    t.push_back(integer("rsi.silence_ms", &R::rsi_silence_ms, 12, 10'000,
                        "no packet for this long: the robot stopped RSI, a fault; at least three cycles")
                    .must([](const R& r) {
                      return r.rsi_silence_ms >= 3 * r.rsi_cycle_ms ? ok() : "must be at least three RSI cycles";
                    }));
    t.push_back(real("standstill_tolerance_mm", &R::standstill_tolerance_mm, 0.001, 10,
                     "motion during lock-in above this voids the field"));
    t.push_back(real("standstill_tolerance_deg", &R::standstill_tolerance_deg, 0.0001, 1,
                     "rotation during lock-in above this voids the field"));
    return t;
  }();
  return table;
}

const KeyTable<LampsConfig>& lamps_keys() {
  using L = LampsConfig;
  static const KeyTable<L> table = [] {
    KeyTable<L> t;
    t.push_back(mode_key<L>());
    add_endpoint(t, "", &L::endpoint, "Modbus TCP of the power controller");
    t.push_back(integer("unit_id", &L::unit_id, 0, 247, "Modbus unit"));
    t.push_back(choice<L, L::Profile>("profile", &L::profile, L::Profile::Generator,
                                      "`setpoint`: thermocell streams the sine; `generator`: the device's own sine",
                                      Need::Required));
    t.push_back(custom<L>(
                    "register_map",
                    {{}, "required", "a file", "register map file (below); its profile must match `profile`"},
                    [](MapReader& map, std::string_view leaf, L& l) {
                      l.register_map_file = map.path(leaf, PathKind::File);
                      l.register_map = load_lamp_registers(l.register_map_file);
                    },
                    [](const L& l) { return YAML::Node(l.register_map_file.string()); }, Need::Required)
                    .must([](const L& l) {
                      const bool generator_map = l.register_map.profile == LampRegisterMap::Profile::Generator;
                      if (generator_map == (l.profile == L::Profile::Generator)) return ok();
                      return "'" + l.register_map.name + "' is a " + (generator_map ? "generator" : "setpoint") +
                             " register map, but profile is " + std::string(to_string(l.profile));
                    }));
    t.push_back(integer("response_timeout_ms", &L::response_timeout_ms, 10, 10'000, "per Modbus request"));
    t.push_back(integer("watchdog_ms", &L::watchdog_ms, 50, 60'000,
                        "device communication watchdog: the device sets 0 % when no telegram arrives in this time; "
                        "must exceed the response timeout")
                    .must([](const L& l) {
                      return l.watchdog_ms > l.response_timeout_ms
                                 ? ok()
                                 : "must be longer than response_timeout_ms, or one slow reply trips the lamps";
                    }));
    t.push_back(real("max_on_time_s", &L::max_on_time_s, 1, 86'400,
                     "the longest one lamp run may last, whatever the plan asks; the daemon switches the lamps off "
                     "at it, in both profiles"));
    t.push_back(
        real("setpoint_rate_hz", &L::setpoint_rate_hz, 1, 1000,
             "setpoint profile telegram rate; the driver refuses a run with fewer than 50 setpoints per period"));
    return t;
  }();
  return table;
}

const KeyTable<ProjectorConfig>& projector_keys() {
  using P = ProjectorConfig;
  static const KeyTable<P> table = [] {
    KeyTable<P> t;
    t.push_back(text("name", &P::name, "unique in the cell; a plan names it for each reference point", Need::Optional)
                    .must([](const P& p) { return p.name.empty() ? "must not be empty" : ok(); }));
    t.push_back(mode_key<P>());
    add_endpoint(t, "", &P::endpoint, "projector TCP API");
    t.push_back(integer("timeout_ms", &P::timeout_ms, 10, kMaxTimeoutMs, "per command"));
    t.push_back(real("max_alignment_residual_mm", &P::max_alignment_residual_mm, 0.001, 10,
                     "refuse to project above this alignment residual"));
    t.push_back(choice<P, P::Mark>("mark", &P::mark, P::Mark::Cross, "the mark projected at a reference point"));
    t.push_back(real("mark_size_mm", &P::mark_size_mm, 0.1, 100, "its size"));
    t.push_back(custom<P>(
        "dialect",
        {{}, "required", "a file", "the projector's command dialect file (`projectors/lap-default.yaml`, below)"},
        [](MapReader& map, std::string_view leaf, P& p) {
          p.dialect_file = map.path(leaf, PathKind::File);
          p.dialect = load_projector_dialect(p.dialect_file);
        },
        [](const P& p) { return YAML::Node(p.dialect_file.string()); }, Need::Required));
    // Its reach (reconstruction/plan/projector_reach.hpp): checked for every reference
    // point of every plan when the daemon starts and by --check-config.
    t.push_back(point_key<P>("position_mm", &P::position_mm, "the beams' origin (its galvo mirrors) in part coordinates"));
    t.push_back(point_key<P>("aim_mm", &P::aim_mm, "a point of its optical axis, in part coordinates")
                    .must([](const P& p) { return (p.aim_mm - p.position_mm).norm() < 1 ? "must differ from position_mm" : ok(); }));
    t.push_back(real("field_of_view_deg", &P::field_of_view_deg, 1, 170,
                     "full cone angle about the axis (a square field's inscribed circle)"));
    t.push_back(real("min_range_mm", &P::min_range_mm, 0, 1e5, "nearest distance it focuses at"));
    t.push_back(real("max_range_mm", &P::max_range_mm, 1, 1e5, "farthest")
                    .must([](const P& p) { return p.max_range_mm <= p.min_range_mm ? "must exceed min_range_mm" : ok(); }));
    t.push_back(real("min_incidence_deg", &P::min_incidence_deg, 0, 89,
                     "least angle between beam and surface (90: square on); a grazing mark is an ellipse"));
    return t;
  }();
  return table;
}

const KeyTable<Feature>& feature_keys() {
  static const KeyTable<Feature> table{text("name", &Feature::first, "GenICam feature name"),
                                       text("value", &Feature::second, "its value")};
  return table;
}

const KeyTable<CameraConfig>& camera_keys() {
  using C = CameraConfig;
  static const KeyTable<C> table = [] {
    KeyTable<C> t;
    t.push_back(mode_key<C>());
    t.push_back(custom<C>(
        "device",
        {{},
         "required for hardware",
         "",
         "IP address (opened directly, no discovery), serial number or Aravis device id (need "
         "`discovery: true`); `Fake_1` is Aravis' in-process fake camera"},
        [](MapReader& map, std::string_view leaf, C& c) {
          c.device = c.mode == DeviceMode::Hardware ? map.text(leaf) : map.text_or(leaf, "");
        },
        [](const C& c) { return YAML::Node(c.device); }));
    t.push_back(integer("buffer_count", &C::buffer_count, 4, 1024, "stream buffers"));
    t.push_back(integer("packet_size_bytes", &C::packet_size_bytes, 0, 9000,
                        "0 negotiates; else 576-9000, never above the path MTU")
                    .must([](const C& c) {
                      return c.packet_size_bytes == 0 || c.packet_size_bytes >= 576
                                 ? ok()
                                 : "expected 0 (negotiate) or 576-9000";
                    }));
    t.push_back(integer("frame_timeout_ms", &C::frame_timeout_ms, 10, kMaxTimeoutMs,
                        "a frame later than this is a timeout; three in a row while streaming: reconnect"));
    t.push_back(boolean("discovery", &C::discovery,
                        "allow broadcast discovery (needed to open by serial number or Aravis id)"));
    t.push_back(boolean("packet_resend", &C::packet_resend, "ask the camera to resend lost stream packets"));
    t.push_back(integer("socket_buffer_bytes", &C::socket_buffer_bytes, 256 * 1024, 256 * 1024 * 1024,
                        "fixed GVSP socket buffer; keep `net.core.rmem_max` at least this large"));
    t.push_back(
        list("features", &C::features, &feature_keys, 0, "GenICam features set in this order after connecting"));
    return t;
  }();
  return table;
}

const KeyTable<PlcConfig>& plc_keys() {
  using P = PlcConfig;
  static const KeyTable<P> table = [] {
    KeyTable<P> t;
    t.push_back(mode_key<P>());
    add_endpoint(t, "", &P::listen, "address thermocell's Modbus TCP server binds to");
    t.push_back(integer("unit_id", &P::unit_id, 0, 247, "Modbus unit"));
    t.push_back(integer("heartbeat_timeout_ms", &P::heartbeat_timeout_ms, 50, 60'000,
                        "a stale PLC heartbeat during a run aborts it"));
    t.push_back(custom<P>(
        "allowed_clients", {{}, "required", "at least 1", "IP addresses allowed to connect (the PLC)"},
        [](MapReader& map, std::string_view leaf, P& p) {
          SequenceReader clients = map.sequence(leaf);
          if (clients.size() == 0) clients.fail_here("expected at least one client address (the PLC)");
          for (std::size_t i = 0; i < clients.size(); ++i) {
            const std::string client = clients.text(i);
            boost::system::error_code ec;
            boost::asio::ip::make_address(client, ec);
            if (ec) clients.fail_at(i, "expected an IP address, got '" + client + "'");
            p.allowed_clients.push_back(client);
          }
        },
        [](const P& p) {
          YAML::Node node(YAML::NodeType::Sequence);
          for (const auto& client : p.allowed_clients) node.push_back(client);
          node.SetStyle(YAML::EmitterStyle::Flow);
          return node;
        },
        Need::Required)
        .must([](const P& p) {
          if (p.allowed_clients.empty()) return std::string("expected at least one client address (the PLC)");
          for (const std::string& client : p.allowed_clients) {
            if (!is_ip_address(client)) return "'" + client + "' is not an IP address";
          }
          return ok();
        }));
    return t;
  }();
  return table;
}

const KeyTable<CalibrationConfig>& calibration_keys() {
  using C = CalibrationConfig;
  static const KeyTable<C> table = [] {
    KeyTable<C> t;
    t.push_back(custom<C>(
        "intrinsics", {{}, "required", "a file", "camera calibration file (below)"},
        [](MapReader& map, std::string_view leaf, C& c) {
          c.intrinsics_file = map.path(leaf, PathKind::File);
          c.intrinsics = load_intrinsics(c.intrinsics_file);
        },
        [](const C& c) { return YAML::Node(c.intrinsics_file.string()); }, Need::Required));
    t.push_back(custom<C>(
        "hand_eye", {{}, "required", "a file", "hand-eye calibration file (below)"},
        [](MapReader& map, std::string_view leaf, C& c) {
          c.hand_eye_file = map.path(leaf, PathKind::File);
          c.flange_from_cam = load_hand_eye(c.hand_eye_file);
        },
        [](const C& c) { return YAML::Node(c.hand_eye_file.string()); }, Need::Required));
    return t;
  }();
  return table;
}

const KeyTable<StorageConfig>& storage_keys() {
  using S = StorageConfig;
  static const KeyTable<S> table{
      path("jobs_root", &S::jobs_root, PathKind::Any, "folder of the job directories"),
      real("min_free_gb", &S::min_free_gb, 0, 1e6,
           "below this free space under `jobs_root`, Start and resume are refused and a running job holds before "
           "its next field (stop reason: storage)"),
      boolean("report_pdf", &S::report_pdf,
              "print each job's report.html to report.pdf with Debian's headless Chromium, after the job completes")};
  return table;
}

const KeyTable<LoggingConfig>& logging_keys() {
  using L = LoggingConfig;
  namespace level = spdlog::level;
  static const KeyTable<L> table{choice<L, level::level_enum>("level", &L::level,
                                                              {{"trace", level::trace},
                                                               {"debug", level::debug},
                                                               {"info", level::info},
                                                               {"warn", level::warn},
                                                               {"error", level::err},
                                                               {"critical", level::critical},
                                                               {"off", level::off}},
                                                              "`THERMOCELL_LOG_LEVEL` overrides"),
                                 path("file", &L::file, PathKind::Any, "rotating log file", Need::Optional),
                                 integer("max_file_mb", &L::max_file_mb, 1, 10'000, "rotation: size of one file"),
                                 integer("max_files", &L::max_files, 1, 1000, "rotation: files kept")};
  return table;
}

const KeyTable<RealtimeConfig>& realtime_keys() {
  using R = RealtimeConfig;
  static const KeyTable<R> table{
      choice<R, R::Policy>("policy", &R::policy, R::Policy::Enforce,
                           "for the RSI thread: `best_effort` warns when refused, `enforce` fails"),
      integer("rsi_priority", &R::rsi_priority, 1, 99, "SCHED_FIFO priority"),
      integer("rsi_cpu", &R::rsi_cpu, -1, 1023, "CPU for the RSI thread, -1 for none"),
      boolean("lock_memory", &R::lock_memory, "mlockall before the RSI loop")};
  return table;
}

const KeyTable<ClockConfig>& clock_keys() {
  using C = ClockConfig;
  static const KeyTable<C> table{
      choice<C, C::Kind>("kind", &C::kind, C::Kind::Scaled, "`scaled` only with every device simulated"),
      custom<C>(
          "scale", {{}, "1", "[1, 10000]", "with `scaled`: clock seconds per real second"},
          [](MapReader& map, std::string_view leaf, C& c) {
            c.scale = c.kind == C::Kind::Scaled ? map.real(leaf, 1, 10'000) : map.real_or(leaf, 1, 1, 1);
          },
          [](const C& c) { return YAML::Node(format_value(c.scale)); })};
  return table;
}

const KeyTable<MqttConfig>& mqtt_keys() {
  using M = MqttConfig;
  static const KeyTable<M> table{
      custom<M>(
          "host", {{}, "required", "IP address", "the plant's MQTT broker"},
          [](MapReader& map, std::string_view leaf, M& m) { m.host = device_address(map, leaf, DeviceMode::Hardware); },
          [](const M& m) { return YAML::Node(m.host); }, Need::Required),
      custom<M>(
          "port", {{}, "1883", "[1, 65535]", ""},
          [](MapReader& map, std::string_view leaf, M& m) {
            if (map.has(leaf)) m.port = static_cast<std::uint16_t>(map.integer(leaf, 1, 65535));
          },
          [](const M& m) { return YAML::Node(m.port); }),
      text("client_id", &M::client_id, "MQTT client id; empty: thermocell-CELL", Need::Optional),
      text("topic_prefix", &M::topic_prefix, "the topics are PREFIX/state and PREFIX/result; empty: thermocell/CELL",
           Need::Optional)
          .must([](const M& m) {
            if (m.topic_prefix.find_first_of("+#") != std::string::npos) return std::string("must not hold the wildcards + or #");
            if (!m.topic_prefix.empty() && (m.topic_prefix.front() == '/' || m.topic_prefix.back() == '/')) {
              return std::string("must not begin or end with /");
            }
            return ok();
          }),
      integer("keepalive_s", &M::keepalive_s, 5, 3600, "MQTT keep-alive: the broker sends the last will after 1.5 times it")};
  return table;
}

const KeyTable<WebConfig>& web_keys() {
  using W = WebConfig;
  static const KeyTable<W> table{
      custom<W>(
          "listen", {{}, "required", "IP:PORT", "where the page is served; 127.0.0.1 keeps it to this machine"},
          [](MapReader& map, std::string_view leaf, W& w) {
            const std::string listen = map.text(leaf);
            const auto colon = listen.rfind(':');
            if (colon == std::string::npos) map.fail(leaf, "expected IP:PORT, got '" + listen + "'");
            std::string host = listen.substr(0, colon);
            if (host.size() > 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
            boost::system::error_code ec;
            boost::asio::ip::make_address(host, ec);
            if (ec) map.fail(leaf, "expected an IP address before the port, got '" + host + "'");
            const std::string port = listen.substr(colon + 1);
            int number = 0;
            const auto [end, error] = std::from_chars(port.data(), port.data() + port.size(), number);
            if (error != std::errc() || end != port.data() + port.size() || number < 1 || number > 65535) {
              map.fail(leaf, "expected a port in [1, 65535] after the colon, got '" + port + "'");
            }
            w.address = host;
            w.port = static_cast<std::uint16_t>(number);
          },
          [](const W& w) {
            const bool v6 = w.address.find(':') != std::string::npos;
            return YAML::Node((v6 ? "[" + w.address + "]" : w.address) + ":" + std::to_string(w.port));
          },
          Need::Required),
      integer("max_clients", &W::max_clients, 1, 1024, "connections at once; the next is answered 503"),
      integer("request_timeout_ms", &W::request_timeout_ms, 100, 600000,
              "a request must arrive whole within it; an idle client is closed after it"),
      path("assets", &W::assets, PathKind::Directory, "the page's files; none: those installed with the daemon",
           Need::Optional),
      path("three_js", &W::three_js, PathKind::Any, "three.js r111 (Debian's libjs-three), served under /three/",
           Need::Optional)};
  return table;
}

const KeyTable<PlanEntry>& plan_entry_keys() {
  static const KeyTable<PlanEntry> table{
      integer("number", &PlanEntry::number, 1, 65535, "what the PLC writes to select the plan (one register)",
              Need::Required),
      custom<PlanEntry>(
          "file", {{}, "required", "a file", "the plan file (below)"},
          [](MapReader& map, std::string_view leaf, PlanEntry& entry) {
            entry.plan = load_plan(map.path(leaf, PathKind::File));
          },
          [](const PlanEntry& entry) { return plan_yaml(entry.plan); }, Need::Required)};
  return table;
}

// A section whose absence switches its feature off, read into the std::optional
// that `access` reaches in the cell (const or not); its keys are documented under
// its name.
template <class S, class T, class Access>
Key<S> optional_section(std::string key, Access access, const KeyTable<T>& (*table)(), std::string meaning) {
  Key<S> k = custom<S>(
      std::move(key), {{}, "none", "", std::move(meaning)},
      [access, table](MapReader& map, std::string_view leaf, S& s) {
        if (!map.has(leaf)) return;
        MapReader sub = map.map(leaf);
        T value;
        read_keys(sub, table(), value);
        access(s) = value;
      },
      [access, table](const S& s) {
        const std::optional<T>& value = access(s);
        return value ? to_yaml(table(), *value) : YAML::Node();
      });
  k.expand = [table](const std::string& prefix, std::vector<KeyDoc>& out) {
    for (KeyDoc& doc : documentation(table(), prefix + ".")) out.push_back(std::move(doc));
  };
  k.in_range = [access, table](const S& s, const std::string& at, std::vector<std::string>& problems) {
    if (const std::optional<T>& value = access(s)) check_keys(table(), *value, at + ".", problems);
  };
  return k;
}

const KeyTable<CellConfig>& cell_keys() {
  using C = CellConfig;
  static const KeyTable<C> table = [] {
    KeyTable<C> t;
    t.push_back(format_key<C>("thermocell-cell-v1"));
    t.push_back(text("name", &C::name, "cell name, in logs and job records"));
    t.push_back(section("devices.robot", &C::robot, &robot_keys));
    t.push_back(section("devices.lamps", &C::lamps, &lamps_keys));
    t.push_back(list<C, ProjectorConfig>(
        "devices.projectors", &C::projectors, &projector_keys, 1,
        "the laser projectors; each reference point and outline goes to one that reaches it",
        {{"name", [](const C&, std::span<const ProjectorConfig> before, const ProjectorConfig& p) {
            const bool twice = std::any_of(before.begin(), before.end(), [&](const auto& q) { return q.name == p.name; });
            return twice ? "projector name '" + p.name + "' appears twice" : ok();
          }}}));
    t.push_back(section("devices.camera", &C::camera, &camera_keys));
    t.push_back(section("devices.plc", &C::plc, &plc_keys));
    t.push_back(section("calibration", &C::calibration, &calibration_keys));
    t.push_back(section("storage", &C::storage, &storage_keys));
    t.push_back(section("logging", &C::logging, &logging_keys, Need::Optional));
    t.push_back(section("realtime", &C::realtime, &realtime_keys, Need::Optional));
    // Compressed time would make the lamps and the robot run off their real timing.
    t.push_back(section("clock", &C::clock, &clock_keys, Need::Optional)
                    .must(
                        [](const C& c) {
                          return c.clock.kind == ClockConfig::Kind::Scaled && !c.all_simulated()
                                     ? "a scaled clock needs every device simulated"
                                     : ok();
                        },
                        "kind"));
    t.push_back(optional_section<C, MqttConfig>(
        "plant.mqtt", [](auto& c) -> auto& { return c.plant.mqtt; }, &mqtt_keys,
        "the plant's MQTT broker: state and results published (README \"Results to the plant\")"));
    t.push_back(optional_section<C, WebConfig>(
        "web", [](auto& c) -> auto& { return c.web; }, &web_keys,
        "the read-only live page (README \"The live page\"); none: no web server"));
    t.push_back(list<C, PlanEntry>(
        "plans", &C::plans, &plan_entry_keys, 1, "the PLC selects a plan by number",
        {{"number", [](const C&, std::span<const PlanEntry> before, const PlanEntry& entry) {
            const bool twice =
                std::any_of(before.begin(), before.end(), [&](const auto& e) { return e.number == entry.number; });
            return twice ? "plan number " + std::to_string(entry.number) + " appears twice" : ok();
          }}}));
    t.push_back(custom<C>(
                    "simulation.scene",
                    {{}, "required when any device is simulated", "a file", "the scene the simulators render (below)"},
                    [](MapReader& map, std::string_view leaf, C& c) {
                      if (map.has(leaf)) c.scene = load_scene(map.path(leaf, PathKind::File));
                    },
                    [](const C& c) { return c.scene ? scene_yaml(*c.scene) : YAML::Node(); })
                    .must([](const C& c) {
                      return c.any_simulated() && !c.scene ? "a simulated device needs a scene: add simulation.scene"
                                                           : ok();
                    }));
    t.push_back(comment<C>());
    return t;
  }();
  return table;
}

// ---- The plan --------------------------------------------------------------------

const KeyTable<PartConfig>& surface_keys() {
  using P = PartConfig;
  static const KeyTable<P> table = [] {
    KeyTable<P> t;
    t.push_back(choice<P, P::Kind>("kind", &P::kind,
                                   {{"flat_plate", P::Kind::FlatPlate},
                                    {"cylinder_sector", P::Kind::CylinderSector},
                                    {"dome_sector", P::Kind::DomeSector}},
                                   "`flat_plate`: `length_mm` x `width_mm` at z = 0; `cylinder_sector`: axis along y "
                                   "through (0, 0, -radius), crest at z = 0; `dome_sector`: apex at the origin",
                                   Need::Required));
    t.push_back(custom<P>(
        "radius_mm", {{}, "required but for a plate", "[10, 100000]", "cylinder or sphere radius"},
        [](MapReader& map, std::string_view leaf, P& p) {
          if (p.kind != P::Kind::FlatPlate) p.radius_mm = map.real(leaf, 10, 1e5);
        },
        [](const P& p) {
          return p.kind != P::Kind::FlatPlate ? YAML::Node(format_value(p.radius_mm)) : YAML::Node();
        }));
    t.push_back(real("length_mm", &P::length_mm, 1, 1e5,
                     "plate x extent, cylinder arc length (along x), dome arc diameter", Need::Required)
                    .must([](const P& p) {
                      if (p.kind == P::Kind::CylinderSector && p.length_mm > 2 * std::numbers::pi * p.radius_mm) {
                        return std::string("arc length exceeds the circumference of the cylinder");
                      }
                      if (p.kind == P::Kind::DomeSector && p.length_mm > std::numbers::pi * p.radius_mm) {
                        return std::string("arc diameter exceeds a hemisphere of that radius");
                      }
                      return ok();
                    }));
    t.push_back(custom<P>(
        "width_mm", {{}, "required but for a dome", "[1, 100000]", "plate y extent, cylinder axial width"},
        [](MapReader& map, std::string_view leaf, P& p) {
          if (p.kind != P::Kind::DomeSector) p.width_mm = map.real(leaf, 1, 1e5);
        },
        [](const P& p) {
          return p.kind != P::Kind::DomeSector ? YAML::Node(format_value(p.width_mm)) : YAML::Node();
        }));
    t.push_back(real("vertex_spacing_mm", &P::vertex_spacing_mm, 0.1, 1000, "mesh resolution", Need::Required));
    return t;
  }();
  return table;
}

const KeyTable<CadTessellation>& tessellation_keys() {
  using T = CadTessellation;
  static const KeyTable<T> table{
      real("chordal_tolerance_mm", &T::chordal_tolerance_mm, 0.001, 10, "largest distance of a triangle from the CAD surface"),
      real("vertex_spacing_mm", &T::vertex_spacing_mm, 0.1, 100,
           "vertices as dense as a square grid of this spacing (edges up to twice it): the 3D model's resolution")};
  return table;
}

const KeyTable<PartConfig>& part_keys() {
  using P = PartConfig;
  static const KeyTable<P> table = [] {
    KeyTable<P> t;
    t.push_back(custom<P>(
        "mesh", {{}, "one of", "an `.stl`, `.ply`, `.step`/`.stp` or `.iges`/`.igs` file",
                 "the part's mesh, or its CAD surface (tessellated), in part coordinates"},
        [](MapReader& map, std::string_view leaf, P& p) {
          if (map.has(leaf) == map.has("surface")) {
            map.fail_here("expected exactly one of 'mesh' (a file) or 'surface' (a shape)");
          }
          if (!map.has(leaf)) return;
          p.kind = P::Kind::MeshFile;
          p.mesh_file = map.path(leaf, PathKind::File);
          std::string ext = p.mesh_file.extension().string();
          std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
          if (ext != ".stl" && ext != ".ply" && !is_cad_file(p.mesh_file)) {
            map.fail(leaf, "expected an .stl, .ply, .step, .stp, .iges or .igs file, got '" + ext + "'");
          }
        },
        [](const P& p) { return p.kind == P::Kind::MeshFile ? YAML::Node(p.mesh_file.string()) : YAML::Node(); }));
    Key<P> tessellation = custom<P>(
        "tessellation", {},
        [](MapReader& map, std::string_view leaf, P& p) {
          if (!map.has(leaf)) return;
          if (p.kind != P::Kind::MeshFile || !is_cad_file(p.mesh_file)) {
            map.fail(leaf, "applies to a STEP or IGES part only (a mesh file is used as it is)");
          }
          MapReader sub = map.map(leaf);
          read_keys(sub, tessellation_keys(), p.tessellation);
        },
        [](const P& p) {
          return p.kind == P::Kind::MeshFile && is_cad_file(p.mesh_file) ? to_yaml(tessellation_keys(), p.tessellation) : YAML::Node();
        });
    tessellation.expand = [](const std::string& prefix, std::vector<KeyDoc>& out) {
      out.push_back({prefix, "", "", "how a STEP or IGES part is meshed"});
      for (KeyDoc& row : documentation(tessellation_keys(), prefix + ".")) out.push_back(std::move(row));
    };
    t.push_back(std::move(tessellation));
    Key<P> surface = custom<P>(
        "surface", {},
        [](MapReader& map, std::string_view leaf, P& p) {
          if (!map.has(leaf)) return;
          MapReader sub = map.map(leaf);
          read_keys(sub, surface_keys(), p);
        },
        [](const P& p) { return p.kind != P::Kind::MeshFile ? to_yaml(surface_keys(), p) : YAML::Node(); });
    surface.expand = [](const std::string& prefix, std::vector<KeyDoc>& out) {
      out.push_back({prefix, "one of", "", "a parametric part (the shapes tests and the simulator generate)"});
      for (KeyDoc& row : documentation(surface_keys(), prefix + ".")) out.push_back(std::move(row));
    };
    t.push_back(std::move(surface));
    return t;
  }();
  return table;
}

const KeyTable<RobotMotion>& motion_keys() {
  using M = RobotMotion;
  static const KeyTable<M> table{
      integer("base", &M::base_number, 0, 32, "KRC $BASE index the field poses are given in", Need::Required),
      integer("tool", &M::tool_number, 0, 16, "KRC $TOOL index commanded (0: flange)", Need::Required),
      choice<M, M::Kind>("motion", &M::motion, M::Kind::Lin, "motion between fields"),
      real("speed_pct", &M::speed_pct, 1, 100, "of the robot's maximum; T1 limits it further")};
  return table;
}

const KeyTable<Excitation>& excitation_keys() {
  using E = Excitation;
  static const KeyTable<E> table{
      real("offset_pct", &E::offset_pct, 0, 100, "mean lamp power", Need::Required),
      real("amplitude_pct", &E::amplitude_pct, 0.1, 100, "the sine swings offset +- amplitude, within 0-100 %",
           Need::Required)
          .must([](const E& e) {
            if (e.amplitude_pct > e.offset_pct) {
              return std::string("must not exceed offset_pct (the lamps cannot go below 0 %)");
            }
            if (e.amplitude_pct + e.offset_pct > 100) {
              return std::string("offset_pct + amplitude_pct must not exceed 100 %");
            }
            return ok();
          })};
  return table;
}

const KeyTable<LockInStep>& lockin_keys() {
  using L = LockInStep;
  static const KeyTable<L> table{
      real("frequency_hz", &L::frequency_hz, kMinLockInHz, kMaxLockInHz,
           "lamp frequency; its depth is mu = sqrt(alpha / (pi f))", Need::Required),
      integer("transient_periods", &L::transient_periods, 0, 100, "discarded while the surface settles",
              Need::Required),
      integer("measurement_periods", &L::measurement_periods, 1, 100, "demodulated", Need::Required),
      real("frame_rate_hz", &L::frame_rate_hz, 1, 1000, "camera rate; at least 10 frames per period", Need::Required)
          .must([](const L& s) {
            return s.frame_rate_hz < kMinFramesPerPeriod * s.frequency_hz
                       ? fmt::format("gives fewer than {} frames per period at {} Hz", kMinFramesPerPeriod,
                                     s.frequency_hz)
                       : ok();
          })};
  return table;
}

const KeyTable<FieldPlan>& field_keys() {
  using F = FieldPlan;
  static const KeyTable<F> table{
      integer("id", &F::id, 1, 65535, "field number, unique in the plan", Need::Required),
      kuka_frame("base_from_cam", &F::base_from_cam, "the camera pose in the base frame (= part coordinates)"),
      custom<F>(
          "reference_points_mm",
          {{},
           "none",
           "",
           "the 3D laser points `[x, y, z]` in part coordinates (at least 4 "
           "unless `pose_method: robot`)"},
          [](MapReader& map, std::string_view leaf, F& f) {
            if (!map.has(leaf)) return;
            SequenceReader points = map.sequence(leaf);
            for (std::size_t j = 0; j < points.size(); ++j) {
              const Eigen::Vector3d p = points.point3(j);
              for (const auto& q : f.reference_points_in_part) {
                if ((p - q).norm() < 1e-6) points.fail_at(j, "the same reference point is listed twice");
              }
              f.reference_points_in_part.push_back(p);
            }
          },
          [](const F& f) {
            YAML::Node node(YAML::NodeType::Sequence);
            for (const auto& p : f.reference_points_in_part) node.push_back(yaml_point(p));
            return node;
          }),
      custom<F>(
          "reference_projectors",
          {{}, "none", "a list of projector names",
           "per reference point, in order, the cell projector that draws it; none: the cell's only projector"},
          [](MapReader& map, std::string_view leaf, F& f) {
            if (!map.has(leaf)) return;
            const SequenceReader names = map.sequence(leaf);
            if (names.size() != f.reference_points_in_part.size()) {
              names.fail_here(fmt::format("names {} projectors for {} reference points", names.size(),
                                          f.reference_points_in_part.size()));
            }
            for (std::size_t j = 0; j < names.size(); ++j) f.reference_projectors.push_back(names.text(j));
          },
          [](const F& f) {
            YAML::Node node(YAML::NodeType::Sequence);
            for (const auto& name : f.reference_projectors) node.push_back(name);
            return node;
          })};
  return table;
}

const KeyTable<PlanConfig>& plan_keys() {
  using P = PlanConfig;
  static const KeyTable<P> table = [] {
    KeyTable<P> t;
    t.push_back(format_key<P>("thermocell-plan-v1"));
    t.push_back(text("name", &P::name, "plan name, in the job records"));
    t.push_back(section("part", &P::part, &part_keys));
    t.push_back(text("material.name", &P::material, "material name"));
    t.push_back(real("material.diffusivity_mm2_s", &P::diffusivity_mm2_s, 1e-3, 1e3,
                     "thermal diffusivity; sets the depth of each frequency", Need::Required));
    t.push_back(real("material.conductivity_w_mk", &P::conductivity_w_mk, 1e-3, 1e3,
                     "through the thickness; with the thickness, the detectable depth per insert kind"));
    t.push_back(real("material.thickness_mm", &P::thickness_mm, 0, 1000, "to the back wall; 0: unknown (thick)"));
    t.push_back(real("material.in_plane_anisotropy", &P::in_plane_anisotropy, 0.01, 100,
                     "diffusivity along the fibres / through the thickness (across the fibres: the same); the heat "
                     "flow round a narrow defect, for its depth"));
    t.push_back(section("robot", &P::robot, &motion_keys));
    t.push_back(choice<P, PoseMethod>("pose_method", &P::pose_method, PoseMethod::Hybrid,
                                      "`pnp` (laser points), `robot` (kinematic chain) or `hybrid`", Need::Required));
    t.push_back(choice<P, FieldOrder>("field_order", &P::field_order, FieldOrder::Spread,
                                      "`spread` keeps consecutive fields apart"));
    t.push_back(section("excitation", &P::excitation, &excitation_keys));
    t.push_back(list<P, LockInStep>(
        "lockin", &P::lockin, &lockin_keys, 1, "the lock-in runs of every field, in order",
        {{"frequency_hz", [](const P&, std::span<const LockInStep> before, const LockInStep& step) {
            const bool twice = std::any_of(before.begin(), before.end(),
                                           [&](const auto& s) { return s.frequency_hz == step.frequency_hz; });
            return twice ? std::string("appears twice in the plan") : ok();
          }}}));
    t.push_back(integer("frames_per_reference_point", &P::frames_per_reference_point, 1, 100,
                        "frames averaged per laser spot"));
    t.push_back(custom<P>(
        "overlays",
        {{}, "none", "a list of `.json` or `.csv` files",
         "CAD lines and points in part coordinates (edges, weld points), laid over the 3D model in model.glb "
         "(reconstruction/mesh/overlay.hpp gives the formats)"},
        [](MapReader& map, std::string_view leaf, P& p) {
          if (!map.has(leaf)) return;
          const SequenceReader files = map.sequence(leaf);
          for (std::size_t j = 0; j < files.size(); ++j) {
            try {
              p.overlays.push_back(load_overlay(files.path(j, PathKind::File)));
            } catch (const std::runtime_error& e) {
              files.fail_at(j, e.what());
            }
          }
        },
        [](const P& p) {
          YAML::Node node(YAML::NodeType::Sequence);
          for (const Overlay& o : p.overlays) node.push_back(o.file.generic_string());
          return node;
        }));
    t.push_back(custom<P>(
        "pod",
        {{},
         "none",
         "a `pod.json` file",
         "the plan's POD study (thermocell-sim pod): the report states its a90/95 per insert kind and depth band as "
         "the "
         "detection capability; none: the report states no capability"},
        [](MapReader& map, std::string_view leaf, P& p) {
          if (!map.has(leaf)) return;
          const std::filesystem::path file = map.path(leaf, PathKind::File);
          try {
            p.pod = load_pod_capability(file);
          } catch (const Error& e) {
            map.fail(leaf, e.what());
          }
        },
        [](const P& p) { return p.pod ? YAML::Node(p.pod->file.generic_string()) : YAML::Node(); }));
    t.push_back(list<P, FieldPlan>("fields", &P::fields, &field_keys, 1, "the fields, measured in `field_order`",
                                   {{"id",
                                     [](const P&, std::span<const FieldPlan> before, const FieldPlan& field) {
                                       const bool twice = std::any_of(before.begin(), before.end(),
                                                                      [&](const auto& f) { return f.id == field.id; });
                                       return twice ? "field id " + std::to_string(field.id) + " appears twice" : ok();
                                     }},
                                    // PnP needs four points at the least (EPnP/LHM); fewer is only allowed when
                                    // the robot alone gives the pose.
                                    {"reference_points_mm",
                                     [](const P& plan, std::span<const FieldPlan>, const FieldPlan& field) {
                                       const std::size_t points = field.reference_points_in_part.size();
                                       if (plan.pose_method == PoseMethod::Robot || points >= 4) return ok();
                                       return "pose_method " + std::string(to_string(plan.pose_method)) +
                                              " needs at least 4 reference points per field, got " +
                                              std::to_string(points);
                                     }}},
                                   ListPrint::Count));
    t.push_back(comment<P>());
    return t;
  }();
  return table;
}

// ---- The scene -------------------------------------------------------------------

const KeyTable<PartDeviation>& part_deviation_keys() {
  using D = PartDeviation;
  static const KeyTable<D> table{
      real("amplitude_mm", &D::amplitude_mm, 0, 100, "peak deviation of the real part from its mesh, along the normal"),
      real("length_mm", &D::length_mm, 1, 1e5, "wavelength of that waviness")};
  return table;
}

const KeyTable<ThermalMaterial>& material_keys() {
  using M = ThermalMaterial;
  static const KeyTable<M> table{
      text("name", &M::name, "material name"),
      real("diffusivity_mm2_s", &M::diffusivity_mm2_s, 1e-3, 1e3, "through the thickness", Need::Required),
      real("conductivity_w_mk", &M::conductivity_w_mk, 1e-3, 1e3, "through the thickness", Need::Required),
      real("thickness_mm", &M::thickness_mm, 0.1, 1000, "to the back wall", Need::Required),
      real("emissivity", &M::emissivity, 0.01, 1, "of the surface", Need::Required),
      real("in_plane_anisotropy", &M::in_plane_anisotropy, 0.01, 100, "diffusivity along the fibres / across them"),
      custom<M>(
          "fibre_direction", {{}, "[1, 0, 0]", "a vector", "the fibre direction in part coordinates"},
          [](MapReader& map, std::string_view leaf, M& m) {
            if (!map.has(leaf)) return;
            const Eigen::Vector3d d = map.point3(leaf);
            if (d.norm() < 1e-9) map.fail(leaf, "must not be the zero vector");
            m.fibre_direction_in_part = d.normalized();
          },
          [](const M& m) { return yaml_point(m.fibre_direction_in_part); })};
  return table;
}

const KeyTable<PlantedDefect>& defect_keys() {
  using D = PlantedDefect;
  static const KeyTable<D> table{
      text("id", &D::id, "unique in the scene"),
      choice<D, D::Shape>("shape", &D::shape, D::Shape::Square, "", Need::Required),
      real("size_mm", &D::size_mm, 0.1, 1000, "diameter or side", Need::Required),
      custom<D>(
          "center_mm", {{}, "required", "a point", "taken to the nearest surface point"},
          [](MapReader& map, std::string_view leaf, D& d) { d.center_in_part = map.point3(leaf); },
          [](const D& d) { return yaml_point(d.center_in_part); }, Need::Required),
      real("depth_mm", &D::depth_mm, 0.01, 1000, "below the surface, less than the thickness", Need::Required),
      choice<D, D::Kind>("kind", &D::kind, D::Kind::AluminiumFoil, "", Need::Required),
      real("thickness_mm", &D::thickness_mm, 0, 100,
           "of the layer; 0: the kind's typical insert (air 0.05, PTFE 0.1, release film 0.05, foil 0.02)")};
  return table;
}

const KeyTable<RobotErrorModel>& robot_error_keys() {
  using R = RobotErrorModel;
  static const KeyTable<R> table{
      real("position_error_min_mm", &R::position_error_min_mm, 0, 100, "absolute position error at the best pose"),
      real("position_error_max_mm", &R::position_error_max_mm, 0, 100, "and at the worst").must([](const R& r) {
        return r.position_error_max_mm < r.position_error_min_mm
                   ? std::string("must not be below position_error_min_mm")
                   : ok();
      }),
      real("orientation_error_deg", &R::orientation_error_deg, 0, 10, "absolute orientation error"),
      real("thermal_drift_mm_per_h", &R::thermal_drift_mm_per_h, 0, 100, "steady drift over the job"),
      real("warm_up_drift_mm", &R::warm_up_drift_mm, 0, 100, "drift until the motors settle (thesis: 1.25)"),
      real("warm_up_minutes", &R::warm_up_minutes, 0.1, 1000, "time constant of that warm-up")};
  return table;
}

const KeyTable<RobotFaults>& robot_fault_keys() {
  using F = RobotFaults;
  constexpr int kMax = 1'000'000;
  static const KeyTable<F> table{
      integer("rsi_drop_every", &F::rsi_drop_every, 0, kMax, "RSI cycles: the robot's packet is lost"),
      integer("rsi_garble_every", &F::rsi_garble_every, 0, kMax, "RSI cycles: the robot sends a malformed packet"),
      integer("rsi_late_every", &F::rsi_late_every, 0, kMax, "RSI cycles: the robot sends a packet late"),
      real("rsi_late_ms", &F::rsi_late_ms, 0, 1000, "by this much"),
      integer("refuse_move", &F::refuse_move, 0, kMax, "this move (from 1) is answered with an error"),
      integer("disconnect_in_move", &F::disconnect_in_move, 0, kMax, "the EKI link drops halfway through this move"),
      integer("estop_in_move", &F::estop_in_move, 0, kMax, "E-stop halfway through this move"),
      real("creep_mm_s", &F::creep_mm_s, 0, 100, "the robot creeps while it should stand still")};
  return table;
}

const KeyTable<RobotSimulation>& robot_simulation_keys() {
  using R = RobotSimulation;
  static const KeyTable<R> table{
      real("max_speed_mm_s", &R::max_speed_mm_s, 1, 10000, "at 100 % velocity"),
      real("max_accel_mm_s2", &R::max_accel_mm_s2, 1, 100000, ""),
      real("max_rotation_deg_s", &R::max_rotation_deg_s, 1, 1000, ""),
      integer("rsi_timeout_packets", &R::rsi_timeout_packets, 1, 100000,
              "late answers in a row before RSI stops, like the ETHERNET object's Timeout"),
      real("rsi_reply_window_ms", &R::rsi_reply_window_ms, 0, 100, "an answer later than this is late; 0: the cycle"),
      section("faults", &R::faults, &robot_fault_keys, Need::Optional)};
  return table;
}

const KeyTable<SceneCamera>& scene_camera_keys() {
  using C = SceneCamera;
  static const KeyTable<C> table{
      custom<C>(
          "intrinsics", {{}, "required", "a file", "the true camera (a camera file)"},
          [](MapReader& map, std::string_view leaf, C& c) {
            c.intrinsics_file = map.path(leaf, PathKind::File);
            c.true_intrinsics = load_intrinsics(c.intrinsics_file);
          },
          [](const C& c) { return YAML::Node(c.intrinsics_file.string()); }, Need::Required),
      kuka_frame("calibration_error", &C::calibration_error, "true flange_from_cam = calibrated * this",
                 Need::Optional),
      real("netd_mk", &C::netd_mk, 1, 1000, "noise-equivalent temperature difference", Need::Required),
      integer("bits", &C::bits, 8, 16, "digitisation depth inside the Mono16 word"),
      real("counts_per_kelvin", &C::counts_per_kelvin, 1, 1e5, "", Need::Required),
      real("ambient_k", &C::ambient_k, 200, 400, ""),
      real("fpn_offset_mk", &C::fpn_offset_mk, 0, 10000, "fixed-pattern offset left after the NUC (sigma per pixel)"),
      real("fpn_gain_pct", &C::fpn_gain_pct, 0, 50, "fixed-pattern gain non-uniformity (sigma per pixel)"),
      integer("bad_pixels", &C::bad_pixels, 0, 100000, "pixels stuck at a random count"),
      real("nuc_drift_mk_per_h", &C::nuc_drift_mk_per_h, 0, 100000, "the offsets' drift since the last NUC")};
  return table;
}

const KeyTable<SceneLamps>& scene_lamps_keys() {
  using L = SceneLamps;
  static const KeyTable<L> table{
      real("irradiance_w_m2", &L::irradiance_w_m2, 1, 1e6, "at 100 % power and normal incidence", Need::Required),
      real("time_constant_s", &L::time_constant_s, 0, 60, "first-order lag of the halogen filament", Need::Required),
      real("edge_falloff", &L::edge_falloff, 0, 0.9, "irradiance lost at the image corners (the lamps' pattern)"),
      real("pattern_nonuniformity_pct", &L::pattern_nonuniformity_pct, 0, 50, "smooth patches of the reflectors (sigma)"),
      real("drift_pct_per_h", &L::drift_pct_per_h, -100, 100, "irradiance drift over a job")};
  return table;
}

const KeyTable<SceneProjector>& scene_projector_keys() {
  using P = SceneProjector;
  static const KeyTable<P> table{
      real("alignment_residual_mm", &P::alignment_residual_mm, 0, 10, "of its fit to the jig's reflectors"),
      real("spot_delta_k", &P::spot_delta_k, 0.01, 100, "heating of a lit mark's centre when laser_power_mw is 0"),
      boolean("pose_error", &P::pose_error, "the true pose is off by a rigid error of the alignment residual's size"),
      real("pointing_jitter_mm", &P::pointing_jitter_mm, 0, 10, "per point, across the beam (sigma)"),
      point_key("position_mm", &P::position_in_part,
                "the beams' origin in part coordinates, for a scene alone (a cell's projectors stand where it says)",
                Need::Optional),
      real("laser_power_mw", &P::laser_power_mw, 0, 1000, "laser power in a spot, absorbed as the emissivity; 0: spot_delta_k"),
      real("beam_diameter_mm", &P::beam_diameter_mm, 0.05, 20, "1/e^2, square to the beam")};
  return table;
}

// The planted defects of a scene, or the inserts of a standard: ids unique (and
// given, where `need_id`), each above the back wall of the file's material.
template <class S>
Key<S> planted_defects_key(std::string key, std::vector<PlantedDefect> S::*member, std::size_t at_least,
                           std::string meaning, std::string noun, bool need_id) {
  return list<S, PlantedDefect>(
      std::move(key), member, &defect_keys, at_least, std::move(meaning),
      {{"id",
        [noun, need_id](const S&, std::span<const PlantedDefect> before, const PlantedDefect& d) {
          if (need_id && d.id.empty()) return "an " + noun + " needs an id";
          const bool twice = std::any_of(before.begin(), before.end(), [&](const auto& e) { return e.id == d.id; });
          return twice ? noun + " id '" + d.id + "' appears twice" : ok();
        }},
       {"depth_mm", [](const S& s, std::span<const PlantedDefect>, const PlantedDefect& d) {
          return d.depth_mm >= s.material.thickness_mm
                     ? fmt::format("must be less than the material thickness ({} mm)", s.material.thickness_mm)
                     : ok();
        }}});
}

const KeyTable<SceneConfig>& scene_keys() {
  using S = SceneConfig;
  static const KeyTable<S> table = [] {
    KeyTable<S> t;
    t.push_back(format_key<S>("thermocell-scene-v1"));
    t.push_back(text("name", &S::name, "scene name"));
    t.push_back(custom<S>(
        "seed", {{}, "1", "[0, 2^63)", "makes a dry run repeatable"},
        [](MapReader& map, std::string_view leaf, S& s) {
          s.seed = static_cast<std::uint64_t>(map.integer_or(leaf, 1, 0, std::numeric_limits<std::int64_t>::max()));
        },
        [](const S& s) { return YAML::Node(s.seed); }));
    t.push_back(section("part", &S::part, &part_keys));
    t.push_back(section("part_deviation", &S::part_deviation, &part_deviation_keys, Need::Optional));
    t.push_back(section("material", &S::material, &material_keys));
    t.push_back(planted_defects_key<S>("defects", &S::defects, 0,
                                       "the planted defects (the truth a dry run is graded against)", "defect", false));
    t.push_back(section("robot_error", &S::robot_error, &robot_error_keys, Need::Optional));
    t.push_back(section("robot", &S::robot, &robot_simulation_keys, Need::Optional));
    t.push_back(section("camera", &S::camera, &scene_camera_keys));
    t.push_back(section("lamps", &S::lamps, &scene_lamps_keys));
    t.push_back(section("projector", &S::projector, &scene_projector_keys, Need::Optional));
    t.push_back(comment<S>());
    return t;
  }();
  return table;
}

// ---- The reference standard's certificate ---------------------------------------------

namespace {

// A calendar date as certificates write it: YYYY-MM-DD, a real day.
bool iso_date(const std::string& text) {
  int y = 0, m = 0, d = 0;
  if (text.size() != 10 || text[4] != '-' || text[7] != '-' ||
      std::sscanf(text.c_str(), "%4d-%2d-%2d", &y, &m, &d) != 3)
    return false;
  constexpr int kDays[] = {31, 29, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
  const bool leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
  return m >= 1 && m <= 12 && d >= 1 && d <= (m == 2 && !leap ? 28 : kDays[m - 1]);
}

template <class S>
Key<S> date_key(std::string key, std::string S::*member, std::string meaning) {
  return custom<S>(
      std::move(key), {{}, "required", "YYYY-MM-DD", std::move(meaning)},
      [member](MapReader& map, std::string_view leaf, S& s) {
        s.*member = map.text(leaf);
        if (!iso_date(s.*member)) map.fail(leaf, "'" + s.*member + "' is not a date YYYY-MM-DD");
      },
      [member](const S& s) { return YAML::Node(s.*member); }, Need::Required);
}

}  // namespace

const KeyTable<StandardTolerances>& standard_tolerance_keys() {
  using T = StandardTolerances;
  static const KeyTable<T> table{
      real("position_mm", &T::position_mm, 0.01, 100, "a found insert's centroid within this of its certified centre"),
      real("depth_mm", &T::depth_mm, 0, 100, "its depth within the larger of this"),
      real("depth_pct", &T::depth_pct, 0, 100, "and this share of its certified depth")};
  return table;
}

const KeyTable<StandardCertificate>& standard_keys() {
  using C = StandardCertificate;
  static const KeyTable<C> table = [] {
    KeyTable<C> t;
    t.push_back(format_key<C>("thermocell-standard-v1"));
    t.push_back(text("id", &C::id, "the block's certificate number, named in every verification and production report",
                     Need::Required));
    t.push_back(text("issuer", &C::issuer, "who measured and certified the block", Need::Required));
    t.push_back(date_key<C>("date", &C::date, "of the certificate"));
    t.push_back(date_key<C>("expiry", &C::expiry, "the last day the certificate is valid").must([](const C& c) {
      // ISO dates compare as text.
      return c.expiry < c.date ? "is before the certificate's date (" + c.date + ")" : ok();
    }));
    t.push_back(section("part", &C::part, &part_keys));
    t.push_back(section("material", &C::material, &material_keys));
    t.push_back(planted_defects_key<C>("inserts", &C::inserts, 1,
                                       "the certified inserts: id, kind, shape, size, depth, centre on the surface",
                                       "insert", true));
    t.push_back(section("tolerances", &C::tolerances, &standard_tolerance_keys));
    t.push_back(comment<C>());
    return t;
  }();
  return table;
}

// ---- The device files ----------------------------------------------------------------

const KeyTable<CameraIntrinsics>& camera_file_keys() {
  using K = CameraIntrinsics;
  static const KeyTable<K> table{
      format_key<K>("thermocell-camera-v1"),
      integer("width_px", &K::width_px, 1, 16384, "image width", Need::Required),
      integer("height_px", &K::height_px, 1, 16384, "image height", Need::Required),
      real("fx", &K::fx, 1, 1e6, "focal length in pixels", Need::Required),
      real("fy", &K::fy, 1, 1e6, "", Need::Required),
      real("cx", &K::cx, 0, 16384, "principal point, within the image", Need::Required).must([](const K& k) {
        return k.cx <= k.width_px ? ok() : std::string("must lie within the image width");
      }),
      real("cy", &K::cy, 0, 16384, "", Need::Required).must([](const K& k) {
        return k.cy <= k.height_px ? ok() : std::string("must lie within the image height");
      }),
      real("skew", &K::skew, -1e3, 1e3, ""),
      real("distortion.k1", &K::k1, -100, 100, "Brown-Conrady, as OpenCV", Need::Required),
      real("distortion.k2", &K::k2, -1000, 1000, "", Need::Required),
      real("distortion.p1", &K::p1, -1, 1, "", Need::Required),
      real("distortion.p2", &K::p2, -1, 1, "", Need::Required),
      real("distortion.k3", &K::k3, -1e4, 1e4, "", Need::Required),
      custom<K>("reprojection_error_px", {{}, "none", "[0, 100]", "of the calibration run, for the record"},
                [](MapReader& map, std::string_view leaf, K&) { map.real_or(leaf, 0, 0, 100); }),
      comment<K>()};
  return table;
}

const KeyTable<HandEyeFile>& hand_eye_keys() {
  using H = HandEyeFile;
  static const KeyTable<H> table{format_key<H>("thermocell-hand-eye-v1"),
                                 kuka_frame("flange_from_cam", &H::flange_from_cam, "the camera in the flange frame"),
                                 real("standoff_mm", &H::standoff_mm, 0, 1e4, "at which it was calibrated"),
                                 comment<H>()};
  return table;
}

const KeyTable<modbus::Register>& register_keys() {
  using R = modbus::Register;
  using T = modbus::ValueType;
  static const KeyTable<R> table{
      custom<R>(
          "address", {{}, "required", "[0, 65535]", "holding register, from 0"},
          [](MapReader& map, std::string_view leaf, R& r) {
            r.address = static_cast<std::uint16_t>(map.integer(leaf, 0, 65535));
          },
          [](const R& r) { return YAML::Node(r.address); }, Need::Required),
      choice<R, T>("type", &R::type, T::F32, "32-bit types take two registers"),
      real("scale", &R::scale, -1e9, 1e9, "engineering value = raw * scale + offset").must([](const R& r) {
        return r.scale != 0 ? ok() : std::string("must not be 0");
      }),
      real("offset", &R::offset, -1e9, 1e9, "")};
  return table;
}

namespace {

using Map = LampRegisterMap;

// A generator register: required with that profile, refused with the other.
Key<Map> generator_register(std::string key, std::optional<modbus::Register> Map::*member) {
  return custom<Map>(
      key, {{}, "generator only", "", "`{address, type, scale, offset}` as the registers above; required with the generator profile, refused with the setpoint one"},
      [member](MapReader& map, std::string_view leaf, Map& m) {
        if (m.profile == Map::Profile::Generator) {
          MapReader sub = map.map(leaf);
          modbus::Register r;
          read_keys(sub, register_keys(), r);
          m.*member = r;
        } else if (map.has(leaf)) {
          map.fail(leaf, "only a generator profile has this register");
        }
      },
      [member](const Map& m) { return m.*member ? to_yaml(register_keys(), *(m.*member)) : YAML::Node(); });
}

const KeyTable<Map>& register_block_keys() {
  static const KeyTable<Map> table{
      section("power_setpoint", &Map::power_setpoint, &register_keys),
      section("power_actual", &Map::power_actual, &register_keys),
      section("status", &Map::status, &register_keys),
      section("watchdog_ms", &Map::watchdog_ms, &register_keys),
      generator_register("frequency_hz", &Map::frequency_hz),
      generator_register("amplitude_pct", &Map::amplitude_pct),
      generator_register("offset_pct", &Map::offset_pct),
      generator_register("run", &Map::run),
      custom<Map>(
          "max_on_time_s", {{}, "none", "", "`{address, type, scale, offset}`: the device's own maximum on-time, where it has one; thermocell writes devices.lamps.max_on_time_s into it"},
          [](MapReader& map, std::string_view leaf, Map& m) {
            if (!map.has(leaf)) return;
            MapReader sub = map.map(leaf);
            modbus::Register r;
            read_keys(sub, register_keys(), r);
            m.max_on_time_s = r;
          },
          [](const Map& m) { return m.max_on_time_s ? to_yaml(register_keys(), *m.max_on_time_s) : YAML::Node(); })};
  return table;
}

// Registers must not overlap: a write to one would change another.
std::string overlap(const Map& m) {
  std::vector<std::pair<int, std::string>> used;
  std::string problem;
  const auto claim = [&](const std::optional<modbus::Register>& r, const std::string& name) {
    if (!r || !problem.empty()) return;
    for (std::size_t w = 0; w < modbus::word_count(r->type); ++w) {
      const int address = r->address + static_cast<int>(w);
      for (const auto& [other, owner] : used) {
        if (other == address && problem.empty()) {
          problem = "register " + std::to_string(address) + " is used by both " + owner + " and " + name;
        }
      }
      used.emplace_back(address, name);
    }
  };
  claim(m.power_setpoint, "power_setpoint");
  claim(m.power_actual, "power_actual");
  claim(m.status, "status");
  claim(m.watchdog_ms, "watchdog_ms");
  claim(m.frequency_hz, "frequency_hz");
  claim(m.amplitude_pct, "amplitude_pct");
  claim(m.offset_pct, "offset_pct");
  claim(m.run, "run");
  claim(m.max_on_time_s, "max_on_time_s");
  return problem;
}

}  // namespace

const KeyTable<LampRegisterMap>& lamp_register_keys() {
  static const KeyTable<Map> table = [] {
    KeyTable<Map> t;
    t.push_back(format_key<Map>("thermocell-lamp-registers-v1"));
    t.push_back(text("name", &Map::name, "the map's name, in messages"));
    t.push_back(choice<Map, Map::Profile>(
        "profile", &Map::profile, {{"setpoint", Map::Profile::Setpoint}, {"generator", Map::Profile::Generator}},
        "`setpoint`: thermocell streams the sine; `generator`: the device's own", Need::Required));
    t.push_back(choice<Map, modbus::WordOrder>("word_order", &Map::word_order, modbus::WordOrder::LowFirst,
                                               "order of the two registers of a 32-bit value"));
    Key<Map> registers = custom<Map>(
        "registers", {},
        [](MapReader& map, std::string_view leaf, Map& m) {
          MapReader sub = map.map(leaf);
          read_keys(sub, register_block_keys(), m);
        },
        [](const Map& m) { return to_yaml(register_block_keys(), m); }, Need::Required);
    registers.expand = [](const std::string& prefix, std::vector<KeyDoc>& out) {
      for (KeyDoc& row : documentation(register_block_keys(), prefix + ".")) out.push_back(std::move(row));
    };
    t.push_back(std::move(registers).must(overlap));
    t.push_back(integer("status_bits.on", &Map::on_bit, 0, 15, "bit of `status`: the lamps are on", Need::Required));
    t.push_back(integer("status_bits.over_temperature", &Map::over_temperature_bit, 0, 15, "", Need::Required));
    t.push_back(integer("status_bits.device_fault", &Map::device_fault_bit, 0, 15, "", Need::Required));
    t.push_back(comment<Map>());
    return t;
  }();
  return table;
}

const KeyTable<projector::Dialect>& dialect_keys() {
  using D = projector::Dialect;
  static const KeyTable<D> table = [] {
    KeyTable<D> t;
    t.push_back(format_key<D>("thermocell-projector-dialect-v1"));
    t.push_back(text("name", &D::name, "the dialect's name"));
    t.push_back(custom<D>(
        "line_end", {{}, "CR LF", "", "what ends a command and a reply"},
        [](MapReader& map, std::string_view leaf, D& d) {
          d.line_end = map.text_or(leaf, "\r\n");
        },
        [](const D& d) { return YAML::Node(d.line_end == "\r\n" ? "CR LF" : d.line_end); }));
    // A plain pair, not a structured binding: clang 14 (the fuzz build) cannot capture one.
    for (const auto& command : std::initializer_list<std::pair<const char*, std::string D::*>>{
             {"hello", &D::hello}, {"alignment", &D::alignment}, {"circle", &D::circle}, {"cross", &D::cross},
             {"polyline_begin", &D::polyline_begin}, {"polyline_point", &D::polyline_point},
             {"polyline_end", &D::polyline_end}, {"blank", &D::blank}, {"status", &D::status}}) {
      const char* key = command.first;
      std::string D::*member = command.second;
      // Every placeholder must be one the driver fills.
      t.push_back(text(std::string("commands.") + key, member,
                       "template; placeholders `{x}` `{y}` `{z}` (mm, part coordinates), `{size}` (mm), `{n}` (points)")
                      .must([member](const D& d) {
                        try {
                          projector::format_command(d.*member, {{"x", 0}, {"y", 0}, {"z", 0}, {"size", 0}, {"n", 0}});
                        } catch (const std::invalid_argument& e) {
                          return std::string(e.what());
                        }
                        return ok();
                      }));
    }
    t.push_back(text("replies.ok", &D::ok, "ECMAScript regular expression for a whole reply line"));
    t.push_back(text("replies.error", &D::error, "captures the code and the text"));
    t.push_back(text("replies.alignment", &D::alignment_reply, "captures the residual in mm").must([](const D& d) {
      try {
        const projector::ReplyParser check(d);
      } catch (const std::invalid_argument& e) {
        return std::string(e.what());
      }
      return ok();
    }));
    t.push_back(comment<D>());
    return t;
  }();
  return table;
}

// ---- Printing ----------------------------------------------------------------------

YAML::Node plan_yaml(const PlanConfig& plan) {
  YAML::Node node(YAML::NodeType::Map);
  node["file"] = plan.file.string();
  for (const auto& entry : to_yaml(plan_keys(), plan)) node[entry.first] = entry.second;
  for (std::size_t i = 0; i < plan.lockin.size(); ++i) {
    const LockInStep& step = plan.lockin[i];
    YAML::Node out = node["lockin"][i];
    out["duration_s"] = format_value((step.transient_periods + step.measurement_periods) / step.frequency_hz);
    out["diffusion_length_mm"] = format_value(thermal_diffusion_length_mm(plan.diffusivity_mm2_s, step.frequency_hz));
    out["phase_depth_mm"] = format_value(phase_depth_mm(plan.diffusivity_mm2_s, step.frequency_hz));
  }
  std::size_t points = 0;
  for (const auto& f : plan.fields) points += f.reference_points_in_part.size();
  node["reference_points"] = points;
  return node;
}

YAML::Node scene_yaml(const SceneConfig& scene) {
  YAML::Node node(YAML::NodeType::Map);
  node["file"] = scene.file.string();
  for (const auto& entry : to_yaml(scene_keys(), scene)) node[entry.first] = entry.second;
  return node;
}

std::string readme_key_table(std::string_view format) {
  if (format == "thermocell-cell-v1") return markdown_rows(documentation(cell_keys()));
  if (format == "thermocell-plan-v1") return markdown_rows(documentation(plan_keys()));
  if (format == "thermocell-scene-v1") return markdown_rows(documentation(scene_keys()));
  if (format == "thermocell-lamp-registers-v1") return markdown_rows(documentation(lamp_register_keys()));
  if (format == "thermocell-camera-v1") return markdown_rows(documentation(camera_file_keys()));
  if (format == "thermocell-hand-eye-v1") return markdown_rows(documentation(hand_eye_keys()));
  if (format == "thermocell-projector-dialect-v1") return markdown_rows(documentation(dialect_keys()));
  if (format == "thermocell-standard-v1") return markdown_rows(documentation(standard_keys()));
  throw std::invalid_argument("no key table for '" + std::string(format) + "'");
}

// ---- check(): the tables' ranges and rules on a struct built anywhere ----------

void RobotLinkConfig::check() const { check_config(robot_keys(), *this, "devices.robot"); }
void LampsConfig::check() const { check_config(lamps_keys(), *this, "devices.lamps"); }
void ProjectorConfig::check() const { check_config(projector_keys(), *this, "projector " + name); }
void CameraConfig::check() const { check_config(camera_keys(), *this, "devices.camera"); }
void PlcConfig::check() const { check_config(plc_keys(), *this, "devices.plc"); }
void PlanConfig::check() const { check_config(plan_keys(), *this, "plan " + name); }
void SceneConfig::check() const { check_config(scene_keys(), *this, "scene " + name); }
void StandardCertificate::check() const {
  check_config(standard_keys(), *this, "standard " + id);
}

void CellConfig::check() const {
  check_config(cell_keys(), *this, "cell " + name);
  // The plans and the scene are read by hand (their own files): their tables run here.
  for (const PlanEntry& entry : plans) entry.plan.check();
  if (scene) scene->check();
}

}  // namespace thermocell::config
