// The simulated cell as a separate machine: softpick-sim in one process, softpick
// in another, talking only through the robot's interfaces on loopback (RTDE or
// Modbus, the program port, the Dashboard server) and the camera's MJPEG stream.
// softpick runs config/sim-external.yaml, a real-cell config (valve on the
// robot's tool output, url camera, its own calibration), pointed at the sim's
// ports; the sim's ground-truth score, written when it is stopped, judges the run.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <fmt/format.h>

#include <fstream>
#include <iostream>
#include <regex>

#include "support/run_command.hpp"
#include "support/sim_external.hpp"
#include "support/sim_process.hpp"
#include "support/temp_dir.hpp"

#ifdef SOFTPICK_SIM_CLI

namespace softpick {
namespace {

using ::testing::HasSubstr;
using testing::run_command;
using testing::SimProcess;
using testing::TempDir;

using testing::read_sim_ports;
using testing::read_text_file;
using testing::SimPorts;
using testing::sim_external_config;

struct Outcome {
  int fruit_seen = 0, picked = 0;
  double loc_err_mm_p95 = 0;
};

Outcome stop_and_score(SimProcess& sim, const std::filesystem::path& score) {
  EXPECT_EQ(sim.stop(SIGTERM, 30.0), 0) << sim.out();
  Outcome o;
  if (!std::filesystem::exists(score)) {
    ADD_FAILURE() << "no score written: " << sim.out();
    return o;
  }
  const YAML::Node json = YAML::LoadFile(score.string());  // JSON is YAML
  o.fruit_seen = json["fruit_seen"].as<int>();
  o.picked = json["picked"].as<int>();
  o.loc_err_mm_p95 = json["loc_err_mm_p95"].IsNull() ? 1e9 : json["loc_err_mm_p95"].as<double>();
  return o;
}

std::vector<std::string> sim_args(const std::filesystem::path& score, std::vector<std::string> extra) {
  std::vector<std::string> a = {SOFTPICK_SIM_CLI, "--scene",
                                (testing::source_dir() / "config/scenes/static_table.yaml").string(),
                                "--rtde-port", "0", "--modbus-port", "0", "--script-port", "0", "--camera-port", "0",
                                "--dashboard-port", "0", "--score-out", score.string()};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}

void expect_table_cleared(const Outcome& o, const std::string& what) {
  ASSERT_EQ(o.fruit_seen, 8) << what;
  // ≥ 99 % of 8 is all of them.
  EXPECT_EQ(o.picked, o.fruit_seen) << what;
  EXPECT_LE(o.loc_err_mm_p95, 2.0) << what;
}

// Over RTDE, with the camera's latency measured first: the sim's stream is
// delayed 40 ms, `softpick calibrate latency` measures it through the same
// stream and writes the file the picking run then uses.
TEST(SimExternal, PicksTheTableOverRtdeWithTheCameraLatencyMeasured) {
  TempDir tmp;
  const auto score = tmp / "score.json";
  SimProcess sim(sim_args(score, {"--seed", "2", "--camera-latency-ms", "40"}), tmp / "sim.err");
  const SimPorts ports = read_sim_ports(sim);
  ASSERT_GT(ports.rtde, 0) << sim.out();
  ASSERT_FALSE(ports.camera_url.empty()) << sim.out();
  const auto latency = tmp.write("calib/latency.yaml", "latency_s: 0.0\n");
  const auto config = sim_external_config(tmp, ports, latency);

  const auto cal = run_command({SOFTPICK_CLI, "calibrate", "latency", "--config", config.string(), "--out",
                                latency.string(), "--cycles", "3"},
                               180);
  ASSERT_EQ(cal.exit_code, 0) << cal.out << cal.err;
  const double latency_s = YAML::LoadFile(latency.string())["latency_s"].as<double>();
  // 40 ms injected, plus the stream's own encode, transfer and decode.
  EXPECT_GT(latency_s, 0.035) << cal.out;
  EXPECT_LT(latency_s, 0.120) << cal.out;
  std::cout << fmt::format("measured camera latency {:.1f} ms (40 ms injected)\n", latency_s * 1e3);

  const auto run = run_command({SOFTPICK_CLI, "run", "--config", config.string(), "--picks", "8", "--duration",
                                "150", "--log-dir", (tmp / "logs").string()},
                               240);
  const Outcome o = stop_and_score(sim, score);
  EXPECT_EQ(run.exit_code, 0) << run.out << run.err;
  expect_table_cleared(o, run.out + run.err);
}

// Over Modbus TCP, with the latency the shipped calibration measured.
TEST(SimExternal, PicksTheTableOverModbus) {
  TempDir tmp;
  const auto score = tmp / "score.json";
  SimProcess sim(sim_args(score, {"--seed", "5"}), tmp / "sim.err");
  const SimPorts ports = read_sim_ports(sim);
  ASSERT_GT(ports.modbus, 0) << sim.out();
  const auto config = sim_external_config(tmp, ports, testing::source_dir() / "calib/sim_external_latency.yaml");
  const auto run = run_command({SOFTPICK_CLI, "run", "--config", config.string(), "--link", "modbus", "--picks", "8",
                                "--duration", "150", "--log-dir", (tmp / "logs").string()},
                               240);
  const Outcome o = stop_and_score(sim, score);
  EXPECT_EQ(run.exit_code, 0) << run.out << run.err;
  EXPECT_THAT(run.out + run.err, HasSubstr("modbus 127.0.0.1"));
  expect_table_cleared(o, run.out + run.err);
}

}  // namespace
}  // namespace softpick

#endif  // SOFTPICK_SIM_CLI
