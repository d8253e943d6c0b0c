// A controller killed with SIGKILL mid-attempt loses no pick record. softpick-sim
// runs a belt in one process; `softpick run` (config/sim-external.yaml, the valve
// on the robot's tool output) in another is killed at a random moment (seeded,
// printed), the robot program's watchdog must stop the arm and vent the valve
// (the sim says so), and softpick is started again on the same log folder, which
// ends the killed attempt as "interrupted". At the end the sim's ground truth —
// every closure of the gripper — is matched against the pick logs: each closure
// belongs to exactly one attempt id, every started attempt has exactly one end.
//
// SigkillRestart.KilledOnceLosesNoPickRecord is in the default suite (≈ 30 s); the
// soak with four kills is the suite LongSigkillRestart, which tests/CMakeLists.txt
// labels "long" (ctest -L long).
// SOFTPICK_SIGKILL_SEED=<n> replays a printed seed.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <random>
#include <regex>
#include <thread>

#include "support/sim_external.hpp"
#include "support/sim_process.hpp"
#include "support/temp_dir.hpp"

#ifdef SOFTPICK_SIM_CLI

namespace softpick {
namespace {

namespace fs = std::filesystem;
using testing::SimProcess;
using testing::TempDir;
using Steady = std::chrono::steady_clock;

double seconds_since(Steady::time_point t) { return std::chrono::duration<double>(Steady::now() - t).count(); }

constexpr double kWatchdogS = 0.5;  // arm.watchdog_timeout_s of config/sim-external.yaml
constexpr double kStopSlackS = 1.5;  // the sim's control cycle and this test's polling on a shared machine

std::vector<fs::path> pick_logs(const fs::path& dir) {
  std::vector<fs::path> out;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec))
    if (it->path().filename().string().rfind("picks-", 0) == 0) out.push_back(it->path());
  std::sort(out.begin(), out.end());
  return out;
}

struct LogLine {
  fs::path file;
  std::string id, outcome;
  double robot_time_s = 0;
};

/// Every whole line of every pick log in `dir` (`torn` counts the others).
std::vector<LogLine> read_pick_logs(const fs::path& dir, int* torn = nullptr) {
  std::vector<LogLine> lines;
  for (const auto& file : pick_logs(dir)) {
    std::ifstream in(file);
    for (std::string text; std::getline(in, text);) {
      if (text.empty()) continue;
      try {
        const YAML::Node j = YAML::Load(text);  // JSON is YAML
        lines.push_back({file, j["id"].as<std::string>(), j["outcome"].as<std::string>(),
                         j["robot_time_s"].as<double>()});
      } catch (const std::exception&) {
        if (torn) ++*torn;
      }
    }
  }
  return lines;
}

int count_ends(const fs::path& dir) {
  int n = 0;
  for (const auto& l : read_pick_logs(dir)) n += l.outcome != "started" && l.outcome != "verified_missed";
  return n;
}

int count_of(const std::string& text, const std::string& needle) {
  int n = 0;
  for (auto at = text.find(needle); at != std::string::npos; at = text.find(needle, at + 1)) ++n;
  return n;
}

/// The state softpick's log (its standard error, --verbose) last moved the cell to, with the transition.
std::string last_state(const std::string& log) {
  static const std::regex transition(R"(\] ([A-Z_]+) → ([A-Z_]+): (.*))");
  std::size_t end = log.size();
  while (end > 0) {
    const std::size_t begin = log.rfind('\n', end - 1);
    const std::size_t from = begin == std::string::npos ? 0 : begin + 1;
    const std::string line = log.substr(from, end - from);
    std::smatch m;
    if (line.find("→") != std::string::npos && std::regex_search(line, m, transition))
      return m[2].str() + " (" + m[1].str() + " → " + m[2].str() + ": " + m[3].str() + ")";
    if (begin == std::string::npos) break;
    end = begin;
  }
  return "(no transition logged)";
}

/// `softpick run` against the sim, in the background.
struct Controller {
  fs::path err;
  std::unique_ptr<SimProcess> proc;
  Controller(const fs::path& config, const fs::path& log_dir, const fs::path& err_file) : err(err_file) {
    proc = std::make_unique<SimProcess>(std::vector<std::string>{SOFTPICK_CLI, "run", "--config", config.string(),
                                                                 "--log-dir", log_dir.string(), "--duration", "900",
                                                                 "--verbose"},
                                        err_file);
  }
  std::string log() const { return testing::read_text_file(err); }
  /// Waits for INIT to end at the look pose.
  bool wait_ready(double timeout_s) const {
    const auto t0 = Steady::now();
    while (seconds_since(t0) < timeout_s) {
      const std::string l = log();
      if (l.find("→ DETECT: at the look pose") != std::string::npos) return true;
      if (proc->out().find("softpick run:") != std::string::npos || l.find("error:") != std::string::npos) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }
};

struct KillReport {
  double at_s = 0;        // since the test started
  double picking_s = 0;   // since the controller reached the look pose
  std::string state;
  double arm_stopped_after_s = -1;
  std::string sim_line;
};

std::uint32_t seed_for(std::uint32_t fallback) {
  if (const char* s = std::getenv("SOFTPICK_SIGKILL_SEED")) return static_cast<std::uint32_t>(std::strtoul(s, nullptr, 10));
  return fallback;
}

void kill_and_restart(int kills, std::uint32_t default_seed) {
  const std::uint32_t seed = seed_for(default_seed);
  std::cout << fmt::format("SIGKILL restart: {} kill(s), seed {} (SOFTPICK_SIGKILL_SEED={} replays it)\n", kills,
                           seed, seed);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> picking_time(3.0, 15.0);
  const auto t_test = Steady::now();

  TempDir tmp;
  const auto score = tmp / "score.json";
  const auto log_dir = tmp / "logs";
  SimProcess sim(testing::sim_external_args("slow_belt.yaml", score, {"--seed", "3"}), tmp / "sim.err");
  const testing::SimPorts ports = testing::read_sim_ports(sim);
  ASSERT_GT(ports.rtde, 0) << sim.out();
  ASSERT_FALSE(ports.camera_url.empty()) << sim.out();
  const auto config =
      testing::sim_external_config(tmp, ports, testing::source_dir() / "calib/sim_external_latency.yaml");

  const std::string stopped_line = "heartbeat unchanged for";
  std::vector<KillReport> reports;
  for (int k = 0; k <= kills; ++k) {
    auto started = std::make_unique<Controller>(config, log_dir, tmp / fmt::format("softpick-{}.err", k));
    // A restart that fails its INIT (seen on a loaded machine: the state stream
    // stalls > 1 s while the arm moves to the look pose) is started again, as a
    // supervisor would; said, and bounded.
    for (int retry = 1; k > 0 && retry <= 2 && !started->wait_ready(60.0); ++retry) {
      std::cout << fmt::format("restart {} failed its INIT, starting it again (retry {}): {}\n", k, retry,
                               last_state(started->log()));
      started->proc->stop(SIGKILL, 10.0);
      started = std::make_unique<Controller>(config, log_dir, tmp / fmt::format("softpick-{}-retry{}.err", k, retry));
    }
    Controller& run = *started;
    ASSERT_TRUE(run.wait_ready(60.0)) << "run " << k << " did not reach the look pose\n"
                                      << run.proc->out() << run.log() << "\nsim:\n"
                                      << sim.out();
    const auto t_ready = Steady::now();
    if (k == kills) {
      // The last run: after a pick of its own ends, stop it as an operator would.
      const int ends_before = count_ends(log_dir);
      while (seconds_since(t_ready) < 30.0 && count_ends(log_dir) == ends_before)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      EXPECT_GT(count_ends(log_dir), ends_before) << "the last run ended no attempt in 30 s\n" << run.log();
      EXPECT_EQ(run.proc->stop(SIGINT, 30.0), 0) << run.proc->out() << run.log();
      break;
    }
    const double pick_for_s = picking_time(rng);
    while (seconds_since(t_ready) < pick_for_s) std::this_thread::sleep_for(std::chrono::milliseconds(5));

    if (!run.proc->running()) {
      // It stopped itself first (a FAULT on a loaded machine ends `softpick run`,
      // the arm made safe by the cell): nothing to kill, so no watchdog trip to
      // see. It is started again like a killed one; its pick log is judged below.
      std::cout << fmt::format("run {} ended by itself before its kill (exit {}): {}\n", k + 1,
                               run.proc->stop(SIGKILL, 1.0), last_state(run.log()));
      continue;
    }
    KillReport rep;
    const int stops_before = count_of(sim.out(), stopped_line);
    rep.at_s = seconds_since(t_test);
    rep.picking_s = seconds_since(t_ready);
    const auto t_kill = Steady::now();
    EXPECT_EQ(run.proc->stop(SIGKILL, 10.0), 128 + SIGKILL);
    rep.state = last_state(run.log());
    // The robot program's watchdog: the arm stopped and the valve vented, said by the sim.
    while (seconds_since(t_kill) < 10.0 && count_of(sim.out(), stopped_line) == stops_before)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    const std::string out = sim.out();
    if (count_of(out, stopped_line) > stops_before) {
      rep.arm_stopped_after_s = seconds_since(t_kill);
      std::size_t at = 0;
      for (int i = 0; i <= stops_before; ++i) at = out.find(stopped_line, i == 0 ? 0 : at + 1);
      rep.sim_line = out.substr(at, out.find('\n', at) - at);
    }
    std::cout << fmt::format("kill {}: at {:.2f} s (after {:.2f} s at work), cell in {}; arm stopped seen after {}: {}\n",
                             k + 1, rep.at_s, rep.picking_s, rep.state,
                             rep.arm_stopped_after_s < 0 ? std::string("NEVER")
                                                         : fmt::format("{:.3f} s", rep.arm_stopped_after_s),
                             rep.sim_line);
    EXPECT_GE(rep.arm_stopped_after_s, 0) << "the sim never reported the watchdog stop\n" << out;
    EXPECT_LE(rep.arm_stopped_after_s, kWatchdogS + kStopSlackS) << rep.sim_line;
    EXPECT_NE(rep.sim_line.find("arm stopped"), std::string::npos) << rep.sim_line;
    EXPECT_NE(rep.sim_line.find("valve vented"), std::string::npos) << rep.sim_line;
    reports.push_back(rep);
  }
  ASSERT_EQ(sim.stop(SIGTERM, 30.0), 0) << sim.out();
  ASSERT_TRUE(fs::exists(score)) << sim.out();

  // ---- the pick logs against the ground truth ----------------------------------------
  int torn = 0;
  const auto lines = read_pick_logs(log_dir, &torn);
  EXPECT_EQ(torn, 0) << "whole, synced lines: a kill cannot tear one";
  struct Attempt {
    std::string id;
    double start_s = 0, end_s = 0;
    std::vector<std::string> ends;
    int closures = 0;
  };
  std::map<std::string, Attempt> by_id;
  int interrupted = 0;
  for (const auto& l : lines) {
    ASSERT_FALSE(l.id.empty()) << l.file << ": a line without an id";
    if (l.outcome == "started") {
      EXPECT_EQ(by_id.count(l.id), 0u) << "attempt " << l.id << " started twice";
      by_id[l.id].id = l.id;
      by_id[l.id].start_s = l.robot_time_s;
    } else if (l.outcome != "verified_missed") {
      ASSERT_EQ(by_id.count(l.id), 1u) << "an end without a start: " << l.id << " " << l.outcome;
      by_id[l.id].ends.push_back(l.outcome);
      by_id[l.id].end_s = l.robot_time_s;
      interrupted += l.outcome.rfind("interrupted:", 0) == 0;
    }
  }
  std::vector<Attempt*> attempts;
  for (auto& [id, a] : by_id) {
    EXPECT_EQ(a.ends.size(), 1u) << "attempt " << id << " has " << a.ends.size() << " ends";
    attempts.push_back(&a);
  }
  std::sort(attempts.begin(), attempts.end(), [](const Attempt* a, const Attempt* b) { return a->start_s < b->start_s; });
  // An interrupted attempt lasts until the next one starts (the arm may close the
  // gripper before the watchdog stops it); an ended one until its end.
  for (std::size_t i = 0; i < attempts.size(); ++i) {
    Attempt& a = *attempts[i];
    if (!a.ends.empty() && a.ends.front().rfind("interrupted:", 0) == 0)
      a.end_s = i + 1 < attempts.size() ? attempts[i + 1]->start_s : std::numeric_limits<double>::infinity();
  }

  const YAML::Node truth = YAML::LoadFile(score.string());
  int closures = 0;
  const YAML::Node records = truth["records"];
  for (std::size_t i = 0; i < records.size(); ++i) {
    const YAML::Node r = records[i];
    if (!r["grasp_time_s"] || r["grasp_time_s"].IsNull()) continue;
    ++closures;
    const double g = r["grasp_time_s"].as<double>();
    std::vector<Attempt*> match;
    for (Attempt* a : attempts)
      if (g >= a->start_s && g <= a->end_s + 0.05) match.push_back(a);
    EXPECT_EQ(match.size(), 1u) << fmt::format("gripper closure at robot time {:.3f} s (fruit {}, {}) matches {} attempts",
                                               g, r["fruit_id"].as<int>(), r["fate"].as<std::string>(), match.size());
    for (Attempt* a : match) ++a->closures;
  }
  for (const Attempt* a : attempts) EXPECT_LE(a->closures, 1) << "attempt " << a->id << " closed the gripper twice";
  std::cout << fmt::format("{} attempts in {} pick logs ({} interrupted), {} gripper closures in the ground truth; "
                           "took {:.1f} s\n",
                           attempts.size(), pick_logs(log_dir).size(), interrupted, closures,
                           seconds_since(t_test));
  EXPECT_GT(closures, 0) << "the runs picked nothing: nothing was checked";
  EXPECT_LE(interrupted, kills);
}

TEST(SigkillRestart, KilledOnceLosesNoPickRecord) { kill_and_restart(1, 20261218); }

TEST(LongSigkillRestart, KilledFourTimesLosesNoPickRecord) { kill_and_restart(4, 4242); }

}  // namespace
}  // namespace softpick

#endif  // SOFTPICK_SIM_CLI
