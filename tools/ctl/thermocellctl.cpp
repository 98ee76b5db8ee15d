// thermocellctl: the operator's command line to a running thermocelld, over its
// Unix socket (one JSON line each way).
//   thermocellctl status | reset | start PLAN | stop | hold | unhold | abort | clear
//   thermocellctl jobs | job ID | resume ID
//   thermocellctl wait STATE[,STATE...] [--timeout S]   until the cell is in one of them
//   thermocellctl summary ID [--json-lines]   a finished job's report in words (or as
//                                           tools/bench figures)
//   thermocellctl project ID (--defect N | --all) | project --off
//                                           the job's defect outlines drawn on the part by the
//                                           laser projector (the cell in Idle or Complete)
//   thermocellctl simulate FAULT [--off]      dry runs: a simulated device's fault, for drills
// The socket is --socket, else $THERMOCELL_SOCKET, else /run/thermocell/thermocelld.sock.
// Exit codes: 0 done, 2 no daemon or bad usage, 3 the daemon refused (its reason on stderr),
// 4 wait timed out or the cell ended in another final state.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdlib>
#include <iostream>
#include <set>
#include <sstream>
#include <thread>

#include "tools/operator_client.hpp"

namespace {

using nlohmann::json;
constexpr int kNoDaemon = 2;
constexpr int kRefused = 3;
constexpr int kWaitFailed = 4;

using Connection = thermocell::tools::OperatorConnection;

// Final states: a wait for something else ends when one of these is reached instead.
const std::set<std::string> kFinal = {"Complete", "Aborted", "Stopped"};

int wait_for(Connection& c, const std::string& states_text, double timeout_s) {
  std::set<std::string> wanted;
  std::stringstream list(states_text);
  for (std::string s; std::getline(list, s, ',');) wanted.insert(s);
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  std::string last;
  while (std::chrono::steady_clock::now() < end) {
    const json status = c.ask({{"command", "status"}})["status"];
    const std::string state = status["state"].get<std::string>();
    if (state != last) {
      std::cerr << "thermocellctl: " << state
                << (status["fields_total"].get<int>() > 0 ? " (" + std::to_string(status["fields_done"].get<int>()) + "/" +
                                                                std::to_string(status["fields_total"].get<int>()) + " fields)"
                                                          : std::string())
                << "\n";
      last = state;
    }
    if (wanted.count(state) != 0) {
      std::cout << status.dump(2) << "\n";
      return 0;
    }
    if (kFinal.count(state) != 0 && state != "Stopped") {
      std::cout << status.dump(2) << "\n";
      std::cerr << "thermocellctl: the cell ended in " << state
                << (status["stop_reason"].get<std::string>().empty() ? "" : ": " + status["stop_reason"].get<std::string>()) << "\n";
      return kWaitFailed;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  std::cerr << "thermocellctl: not in " << states_text << " after " << timeout_s << " s (last " << last << ")\n";
  return kWaitFailed;
}

std::string decimals(const json& v) {
  if (!v.is_number()) return "-";
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(2);
  s << v.get<double>();
  return s.str();
}

std::string mm(const json& v) { return v.is_number() ? decimals(v) + " mm" : "-"; }

const json& or_null(const json& object, const char* key) {
  static const json kNull;
  return object.is_object() && object.contains(key) ? object[key] : kNull;
}

// What tools/demo prints at the end: where the results are, and how they compare
// with the simulator's truth when there is one.
// The projector answers each outline's lines one by one: the daemon accepts at
// once, and its status tells when they are all lit.
int await_projection(Connection& c) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < end) {
    const json status = c.ask({{"command", "status"}})["status"];
    const json projection = status.value("projection", json());
    const std::string state = projection.value("state", "");
    if (state == "lit" || state == "blank") {
      std::cout << projection.dump(2) << "\n";
      return 0;
    }
    if (state != "drawing" && state != "blanking") {
      std::cerr << "thermocellctl: projection " << (state.empty() ? "gone (the cell moved on)" : state) << ": "
                << projection.value("error", "") << "\n";
      return kRefused;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  std::cerr << "thermocellctl: the projector did not finish within 60 s\n";
  return kWaitFailed;
}

int summary(const json& job, bool json_lines) {
  const json& report = or_null(job, "report");
  if (!report.is_object()) {
    std::cerr << "thermocellctl: job " << job.value("id", "") << " has no report (last event: " << job.value("last_event", "")
              << ")\n";
    return kRefused;
  }
  const json& truth = or_null(report, "truth");
  const json& timings = report["timings"];
  if (json_lines) {
    const auto line = [](const std::string& metric, const json& value, const std::string& unit) {
      if (!value.is_null()) std::cout << json{{"bench", "dryrun"}, {"case", "demo"}, {"metric", metric}, {"value", value}, {"unit", unit}}.dump() << "\n";
    };
    line("wall_s", timings["wall_s"], "s");
    line("simulated_measurement_s", timings["measurement_s"], "s");
    line("model_build_s", timings["model_build_s"], "s");
    line("fields", report["fields"].size(), "fields");
    line("defects_reported", report["defects"].size(), "defects");
    line("frames_lost", report["devices"]["frames_lost"], "frames");
    line("rsi_late_replies", or_null(or_null(report["devices"], "robot"), "rsi_late_replies"), "cycles");
    line("pnp_rms_px_mean", or_null(or_null(report["poses"], "pnp_rms_px"), "mean"), "px");
    line("robot_vs_pnp_mm_mean", or_null(or_null(report["poses"], "robot_vs_pnp_mm"), "mean"), "mm");
    // The truth's figures come from the grader (thermocell-sim grade), which reads
    // the scene and report.json from outside: tools/demo --json-lines prints them.
    return 0;
  }
  const std::string dir = job.value("dir", "");
  std::cout << "job " << job.value("id", "") << " (" << report["plan"].value("name", "") << ", pose method "
            << report["plan"].value("pose_method", "") << ")\n"
            << "  report  " << dir << "/report.json\n"
            << "  model   " << dir << "/model/ (";
  for (std::size_t i = 0; i < report["model_files"].size(); ++i) std::cout << (i ? ", " : "") << report["model_files"][i].get<std::string>();
  std::cout << ")\n  fields  " << report["fields"].size() << ", coverage "
            << static_cast<int>(100 * report["coverage"].value("seen_fraction", 0.0)) << " % of the part\n";
  std::cout << "  time    " << static_cast<int>(timings.value("wall_s", 0.0)) << " s wall for "
            << static_cast<int>(timings.value("measurement_s", 0.0)) << " s of simulated measurement; model built in "
            << static_cast<int>(1000 * timings.value("model_build_s", 0.0)) << " ms\n";
  std::cout << "  defects " << report["defects"].size() << " reported\n";
  const json& claims = or_null(report, "claims");
  const std::string narrowest =
      claims.is_object() && claims.contains("depth_min_diameter_to_depth") ? claims["depth_min_diameter_to_depth"].dump() : "?";
  for (const json& d : report["defects"]) {
    const json& c = d["centroid_mm"];
    std::cout << "    #" << d["id"] << " at (" << static_cast<int>(c[0].get<double>()) << ", " << static_cast<int>(c[1].get<double>())
              << ", " << static_cast<int>(c[2].get<double>()) << ") mm, " << static_cast<int>(d["equivalent_diameter_mm"].get<double>())
              << " mm across, " << d["depth_class"].get<std::string>();
    const json& e = or_null(d, "depth_estimate");
    if (e.is_object()) {
      std::cout << ", depth " << mm(e["depth_mm"]) << " +- " << mm(e["uncertainty_mm"]) << " (as " << e.value("kind", "")
                << (!e.value("wide_enough", true) ? "; narrower than " + narrowest + " depths, outside the lateral model: a guess"
                    : e.value("constrained", false) ? ""
                                                    : "; under 5 sigma at two frequencies: a guess")
                << ")";
    }
    std::cout << "\n";
  }
  if (truth.is_object()) {
    const bool by_pod = truth.value("expected_by", "") == "pod_study";
    std::cout << "  against the simulator's truth (scene " << truth.value("scene", "") << "):\n"
              << "    planted defects found " << truth["planted_found"] << " of " << truth["planted_expected"]
              << (by_pod ? " at least their band's a90/95 across (the plan's POD study)"
                         : " within their kind's detectable depth")
              << ", false " << truth["false_positives"].size() << "\n";
    for (const json& m : truth["matches"]) {
      std::cout << "    " << m["planted"].get<std::string>() << " <- #" << m["defect"] << ": localisation error "
                << mm(m["localisation_error_mm"]) << (m.value("fragment", false) ? " (fragment)" : "");
      if (m.contains("depth_mm")) {
        std::cout << ", depth " << mm(m["depth_mm"]) << " (off by " << mm(m["depth_error_mm"])
                  << (m.value("depth_in_model_domain", true) ? ")" : "; outside the depth model's domain)");
      }
      std::cout << "\n";
    }
    for (const json& m : truth["missed"]) std::cout << "    " << m["planted"].get<std::string>() << ": missed\n";
    for (const json& b : truth["beyond_detectable_depth"]) {
      std::string where;
      for (const json& r : b.contains("shows_at_mm") ? b["shows_at_mm"] : json::array()) {
        if (r.is_array() && r.size() == 2) where += (where.empty() ? "" : ", ") + decimals(r[0]) + "-" + mm(r[1]);
      }
      std::string why = where.empty() ? "beyond the detectable depth of " + b.value("kind", "") + " (" +
                                            mm(b["detectable_depth_mm"]) + ")"
                                      : "outside the depths where " + b.value("kind", "") + " shows (" + where + ")";
      if (by_pod) {
        why = b.contains("a90_95_mm") && b["a90_95_mm"].is_number()
                  ? mm(b["size_mm"]) + " across, under its band's a90/95 of " + mm(b["a90_95_mm"])
                  : mm(b["size_mm"]) + " across, in a band the POD study gives no a90/95 for";
      }
      std::cout << "    " << b["planted"].get<std::string>() << " (" << b.value("kind", "") << ") at "
                << mm(b["depth_mm"]) << ": " << why << ", " << (b.value("found", false) ? "found anyway" : "not found")
                << "\n";
    }
    std::cout << "    pose error on the part per field: mean " << mm(or_null(truth["pose_error_mm"], "mean")) << ", max "
              << mm(or_null(truth["pose_error_mm"], "max")) << " (robot pose alone: mean "
              << mm(or_null(truth["robot_pose_error_mm"], "mean")) << ")\n      ";
    int n = 0;
    for (const json& f : report["fields"]) {
      if (!f.contains("pose_error_mm")) continue;
      std::cout << "F" << f["field"] << " " << mm(f["pose_error_mm"]["mean_mm"]) << (++n % 6 == 0 ? "\n      " : "  ");
    }
    std::cout << "\n";
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"thermocellctl: command a running thermocelld"};
  std::string socket_path = std::getenv("THERMOCELL_SOCKET") != nullptr ? std::getenv("THERMOCELL_SOCKET")
                                                                         : "/run/thermocell/thermocelld.sock";
  app.add_option("--socket", socket_path, "thermocelld's operator socket")->capture_default_str();
  app.require_subcommand(1);
  for (const char* name : {"status", "reset", "stop", "hold", "unhold", "abort", "clear", "jobs"}) {
    app.add_subcommand(name, std::string("send ") + name);
  }
  std::string plan, job_id, states;
  double timeout_s = 600;
  app.add_subcommand("start", "start a new job of PLAN (its number in the cell file, its name or a plan file)")
      ->add_option("PLAN", plan)
      ->required();
  app.add_subcommand("resume", "continue job ID with the fields not yet complete")->add_option("ID", job_id)->required();
  app.add_subcommand("job", "one job's summary and report")->add_option("ID", job_id)->required();
  bool json_lines = false;
  CLI::App* summary_command = app.add_subcommand("summary", "a finished job's report in words");
  summary_command->add_option("ID", job_id)->required();
  summary_command->add_flag("--json-lines", json_lines, "the figures as tools/bench JSON lines");
  std::string fault;
  bool fault_off = false;
  CLI::App* simulate = app.add_subcommand("simulate", "dry runs: set a simulated device's fault (a fault drill)");
  simulate->add_option("FAULT", fault, "e.g. lamps_silent, camera_freeze, robot_estop (the daemon lists them)")->required();
  simulate->add_flag("--off", fault_off, "clear the fault again");
  int defect = 0;
  bool all_defects = false, projector_off = false;
  CLI::App* project = app.add_subcommand("project", "draw a job's defect outlines on the part with the laser projector");
  project->add_option("ID", job_id, "the job whose report.json holds the outlines");
  CLI::Option* one = project->add_option("--defect", defect, "one defect, by its number in the report");
  CLI::Option* all = project->add_flag("--all", all_defects, "every defect of the job");
  CLI::Option* off = project->add_flag("--off", projector_off, "blank the projector");
  one->excludes(all)->excludes(off);
  all->excludes(off);
  CLI::App* wait = app.add_subcommand("wait", "wait until the cell is in one of STATES (comma-separated)");
  wait->add_option("STATES", states)->required();
  wait->add_option("--timeout", timeout_s, "seconds")->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kNoDaemon;
  }
  const std::string command = app.get_subcommands().front()->get_name();
  try {
    Connection c(socket_path);
    if (command == "wait") return wait_for(c, states, timeout_s);
    if (command == "summary") {
      const json answer = c.ask({{"command", "job"}, {"job", job_id}});
      if (!answer.value("ok", false)) {
        std::cerr << "thermocellctl: " << answer.value("error", "") << "\n";
        return kRefused;
      }
      return summary(answer, json_lines);
    }
    if (command == "project") {
      json request = {{"command", "project"}};
      if (projector_off) {
        request["off"] = true;
      } else if (job_id.empty() || (!all_defects && one->count() == 0)) {
        std::cerr << "thermocellctl: project needs ID and --defect N or --all, or --off\n";
        return kNoDaemon;
      } else {
        request["job"] = job_id;
        if (all_defects) request["all"] = true;
        if (one->count() > 0) request["defect"] = defect;
      }
      const json answer = c.ask(request);
      if (!answer.value("ok", false)) {
        std::cerr << "thermocellctl: project refused: " << answer.value("error", "") << "\n";
        return kRefused;
      }
      return await_projection(c);
    }
    json request = {{"command", command}};
    if (command == "start") request["plan"] = plan;
    if (command == "resume" || command == "job") request["job"] = job_id;
    if (command == "simulate") {
      request["fault"] = fault;
      request["on"] = !fault_off;
    }
    const json answer = c.ask(request);
    std::cout << answer.dump(2) << "\n";
    if (!answer.value("ok", false)) {
      std::cerr << "thermocellctl: " << command << " refused: " << answer.value("error", "") << "\n";
      return kRefused;
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "thermocellctl: " << e.what() << "\n";
    return kNoDaemon;
  }
}
