#pragma once
// softpick-sim as a separate machine for a test: its service ports read from its
// output, config/sim-external.yaml pointed at them, its command line. The same
// steps as tests/cli/test_cli_sim_external.cpp, shared for other external tests.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <regex>
#include <string>
#include <vector>

#include "support/sim_process.hpp"
#include "support/temp_dir.hpp"

namespace softpick::testing {

inline std::string read_text_file(const std::filesystem::path& p) {
  std::ifstream in(p);
  return {std::istreambuf_iterator<char>(in), {}};
}

struct SimPorts {
  int rtde = 0, modbus = 0, program = 0, dashboard = 0;
  std::string camera_url;
};

/// Waits for softpick-sim's service lines.
inline SimPorts read_sim_ports(SimProcess& sim) {
  SimPorts p;
  auto port_of = [&](const std::string& name) {
    const auto m = sim.wait_for(std::regex(name + R"( 127\.0\.0\.1:([1-9][0-9]*)\n)"), 60.0);
    return m.empty() ? 0 : std::stoi(m[1]);
  };
  p.rtde = port_of("rtde");
  p.modbus = port_of("modbus");
  p.program = port_of("program");
  p.dashboard = port_of("dashboard");
  const auto m = sim.wait_for(std::regex(R"(camera (http://127\.0\.0\.1:[1-9][0-9]*/stream\.mjpg)\n)"), 60.0);
  if (!m.empty()) p.camera_url = m[1];
  return p;
}

/// config/sim-external.yaml pointed at the sim's ephemeral ports, its relative
/// paths made absolute, the latency file `latency_file`; written into `tmp`.
inline std::filesystem::path sim_external_config(const TempDir& tmp, const SimPorts& p,
                                                 const std::filesystem::path& latency_file) {
  std::string yaml = read_text_file(source_dir() / "config/sim-external.yaml");
  const std::string src = source_dir().string();
  // The first "  key: value" line's value becomes `value` (its comment stays).
  auto set = [&](const std::string& key, const std::string& value) {
    const std::string head = "\n  " + key + ": ";
    const auto at = yaml.find(head);
    if (at == std::string::npos) {
      ADD_FAILURE() << key << " not in config/sim-external.yaml";
      return;
    }
    const auto from = at + head.size();
    const auto to = yaml.find_first_of(" \n", from);
    yaml.replace(from, to - from, value);
  };
  set("rtde_port", std::to_string(p.rtde));
  set("modbus_port", std::to_string(p.modbus));
  set("script_port", std::to_string(p.program));
  set("dashboard_port", std::to_string(p.dashboard));
  set("device", p.camera_url);
  set("latency_file", latency_file.string());
  yaml = std::regex_replace(yaml, std::regex("\\.\\./(calib|firmware)/"), src + "/$1/");
  return tmp.write("sim-external.yaml", yaml);
}

#ifdef SOFTPICK_SIM_CLI
/// softpick-sim's command line: `scene` (a file in config/scenes), every port
/// ephemeral, the ground-truth score written to `score` when it is stopped.
inline std::vector<std::string> sim_external_args(const std::string& scene, const std::filesystem::path& score,
                                                  const std::vector<std::string>& extra) {
  std::vector<std::string> a = {SOFTPICK_SIM_CLI, "--scene", (source_dir() / "config/scenes" / scene).string(),
                                "--rtde-port", "0", "--modbus-port", "0", "--script-port", "0", "--camera-port", "0",
                                "--dashboard-port", "0", "--score-out", score.string()};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}
#endif

}  // namespace softpick::testing
