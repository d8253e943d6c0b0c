#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <regex>

#include "softpick/config/cell_config.hpp"
#include "softpick/core/errors.hpp"
#include "support/sim_config_text.hpp"
#include "support/temp_dir.hpp"

using ::testing::HasSubstr;
using softpick::ConfigError;
using softpick::load_cell_config;
using softpick::testing::source_dir;
using softpick::testing::TempDir;

namespace {

using softpick::testing::line_containing;
using softpick::testing::sim_with;
using softpick::testing::sim_yaml;

// The shipped sim config without its (last) monitor: section, for tests that write their own.
std::string sim_without_monitor() {
  std::string s = sim_yaml();
  const auto at = s.find("\nmonitor:\n");
  EXPECT_NE(at, std::string::npos) << "config/sim.yaml has no monitor: section";
  if (at != std::string::npos) s.erase(at + 1);
  return s;
}

}  // namespace

TEST(CellConfig, ShippedConfigsLoad) {
  for (const char* name : {"sim.yaml", "real-rtde.yaml", "real-modbus.yaml"}) {
    SCOPED_TRACE(name);
    const auto c = load_cell_config(source_dir() / "config" / name);
    EXPECT_FALSE(c.name.empty());
    EXPECT_EQ(c.vision.method, softpick::DetectionMethod::chroma);
    EXPECT_EQ(c.vision.threshold.threshold, 135);
  }
  const auto sim = load_cell_config(source_dir() / "config" / "sim.yaml");
  EXPECT_EQ(sim.arm.link, softpick::ArmLink::sim);
  EXPECT_EQ(load_cell_config(source_dir() / "config" / "real-rtde.yaml").arm.link, softpick::ArmLink::rtde);
  EXPECT_EQ(load_cell_config(source_dir() / "config" / "real-modbus.yaml").arm.link, softpick::ArmLink::modbus);
  EXPECT_DOUBLE_EQ(sim.back_projection.fruit_half_height_m, 0.035);
  EXPECT_NEAR(sim.look_pose[3], 3.14159265, 1e-9);
}

TEST(CellConfig, RobotOutputValveReadsItsOutputAndPin) {
  TempDir dir;
  const auto path = dir.write(
      "cell.yaml", sim_with("  kind: sim                 # sim | gpiod",
                            "  kind: robot_output\n  output: standard\n  pin: 5\n  confirm_timeout_s: 0.3"));
  const auto c = load_cell_config(path);
  EXPECT_EQ(c.valve.kind, softpick::ValveKind::robot_output);
  EXPECT_EQ(c.valve.output, softpick::RobotOutputKind::standard);
  EXPECT_EQ(c.valve.pin, 5);
  EXPECT_DOUBLE_EQ(c.valve.confirm_timeout_s, 0.3);
}

TEST(CellConfig, DashboardPortAndRecoverySection) {
  // The shipped configs: the real cells' Dashboard server on 29999, the sim's on a free port.
  for (const char* name : {"real-rtde.yaml", "real-modbus.yaml"}) {
    SCOPED_TRACE(name);
    const auto c = load_cell_config(source_dir() / "config" / name);
    EXPECT_EQ(c.arm.dashboard_port, 29999);
    EXPECT_FALSE(c.recovery.unlock_protective_stop);
    EXPECT_DOUBLE_EQ(c.recovery.dashboard_timeout_s, 1.0);
  }
  const auto sim = load_cell_config(source_dir() / "config" / "sim.yaml");
  EXPECT_EQ(sim.arm.dashboard_port, 0);
  EXPECT_FALSE(sim.recovery.unlock_protective_stop);

  TempDir dir;
  // Both optional: without them, 0 for the in-process sim (a free port), 29999
  // toward a real controller, and the recovery policy's defaults.
  std::string bare = sim_with("  dashboard_port: 0 ", "  # dashboard_port: 0 ");
  const auto section = bare.find("recovery:\n");
  ASSERT_NE(section, std::string::npos);
  bare.erase(section, bare.find("\n\n", section) - section);
  const auto d = load_cell_config(dir.write("bare.yaml", bare));
  EXPECT_EQ(d.arm.dashboard_port, 0);
  EXPECT_FALSE(d.recovery.unlock_protective_stop);
  EXPECT_DOUBLE_EQ(d.recovery.dashboard_timeout_s, 1.0);
  bare.replace(bare.find("link: sim "), 10, "link: rtde ");
  EXPECT_EQ(load_cell_config(dir.write("rtde.yaml", bare)).arm.dashboard_port, 29999);

  const auto set = load_cell_config(dir.write(
      "set.yaml", sim_with("  unlock_protective_stop: false", "  unlock_protective_stop: true")));
  EXPECT_TRUE(set.recovery.unlock_protective_stop);
}

TEST(CellConfig, RelativePathsResolveAgainstTheConfigFolder) {
  TempDir dir;
  const auto path = dir.write("cells/a/cell.yaml", sim_yaml());
  const auto c = load_cell_config(path);
  EXPECT_EQ(c.camera.intrinsics_file, (dir.path() / "cells/calib/sim_intrinsics.yaml").lexically_normal());
  EXPECT_EQ(c.arm.program_file, (dir.path() / "cells/firmware/softpick.script").lexically_normal());
}

struct BadConfig {
  const char* name;
  std::string yaml;
  std::string key;       // expected dotted key in the message ("" = none)
  std::string expected;  // expected fragment of the message
  std::string line_of;   // text whose line the error must point at ("" = don't check)
};

void PrintTo(const BadConfig& b, std::ostream* os) { *os << b.name; }

class MalformedConfig : public ::testing::TestWithParam<BadConfig> {};

TEST_P(MalformedConfig, NamesFileLineKeyAndExpectation) {
  const BadConfig& bad = GetParam();
  TempDir dir;
  const auto path = dir.write("cell.yaml", bad.yaml);
  try {
    load_cell_config(path);
    FAIL() << "no error for " << bad.name;
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    EXPECT_THAT(what, HasSubstr(path.string())) << what;
    EXPECT_THAT(what, HasSubstr(bad.expected)) << what;
    if (!bad.key.empty()) {
      EXPECT_EQ(e.key(), bad.key) << what;
      EXPECT_THAT(what, HasSubstr("key '" + bad.key + "'")) << what;
    }
    if (!bad.line_of.empty()) {
      EXPECT_EQ(e.line(), line_containing(bad.yaml, bad.line_of)) << what;
      EXPECT_THAT(what, HasSubstr(path.string() + ":" + std::to_string(e.line()) + ":")) << what;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    Errors, MalformedConfig,
    ::testing::Values(
        BadConfig{"wrong type", sim_with("threshold: 135", "threshold: bright"), "vision.threshold.threshold",
                  "expected an integer in [0, 255], got 'bright'", "threshold: bright"},
        BadConfig{"out of range", sim_with("threshold: 135", "threshold: 300"), "vision.threshold.threshold",
                  "expected an integer in [0, 255], got 300", "threshold: 300"},
        BadConfig{"even kernel", sim_with("blur_kernel_px: 5", "blur_kernel_px: 4"), "vision.threshold.blur_kernel_px",
                  "expected an odd integer, got 4", "blur_kernel_px: 4"},
        BadConfig{"unknown key", sim_with("  safe_state: vent", "  safe_state: vent\n  saftey: 1"), "valve.saftey",
                  "unknown key", "saftey: 1"},
        BadConfig{"unknown top-level key", sim_yaml() + "\nlook_pos: [0, 0, 0, 0, 0, 0]\n", "look_pos", "unknown key",
                  "look_pos:"},
        BadConfig{"missing required", sim_with("  belt_height_m: 0.0\n", ""), "back_projection.belt_height_m",
                  "missing required key", ""},
        BadConfig{"missing section", sim_with("valve:", "valves:"), "valve", "missing required key", ""},
        BadConfig{"bad choice", sim_with("method: chroma ", "method: hsv "), "vision.method",
                  "expected one of threshold, chroma, got 'hsv'", "method: hsv"},
        BadConfig{"bad link", sim_with("link: sim ", "link: ethercat "), "arm.link",
                  "expected one of sim, rtde, modbus, got 'ethercat'", "link: ethercat"},
        BadConfig{"short pose", sim_with("look_pose: [-0.06, -0.40, 0.62, 3.14159265, 0.0, 0.0]", "look_pose: [0.0, -0.40, 0.45]"),
                  "look_pose", "expected a list of 6 numbers, got a list of 3", "look_pose:"},
        BadConfig{"non-numeric list element", sim_with("workspace_min_m: [-0.70,", "workspace_min_m: [low,"),
                  "arm.workspace_min_m", "element 0 of the list: expected a finite number, got 'low'", "workspace_min_m"},
        BadConfig{"workspace inverted", sim_with("workspace_max_m: [0.70,", "workspace_max_m: [-0.90,"),
                  "arm.workspace_max_m", "axis x", "workspace_max_m"},
        BadConfig{"watchdog shorter than two heartbeats", sim_with("watchdog_timeout_s: 0.5", "watchdog_timeout_s: 0.08"),
                  "arm.watchdog_timeout_s", "at least two heartbeat periods", "watchdog_timeout_s"},
        BadConfig{"negative speed", sim_with("max_speed_m_s: 1.0", "max_speed_m_s: -1"), "arm.max_speed_m_s",
                  "expected a number in [0.001, 3], got -1", "max_speed_m_s"},
        BadConfig{"negative hold", sim_with("entering_hold_s: 1.0", "entering_hold_s: -0.5"),
                  "picking.entering_hold_s", "expected a number in [0, 10], got -0.5", "entering_hold_s"},
        BadConfig{"not a number", sim_with("fruit_half_height_m: 0.035", "fruit_half_height_m: .nan"),
                  "back_projection.fruit_half_height_m", "expected a finite number", "fruit_half_height_m"},
        BadConfig{"section is a scalar", sim_with("back_projection:\n", "back_projection: 3\nunused:\n"), "back_projection",
                  "expected a map, got '3'", ""},
        BadConfig{"robot output pin out of range",
                  sim_with("  kind: sim                 # sim | gpiod", "  kind: robot_output\n  output: tool\n  pin: 2"),
                  "valve.pin", "expected an integer in [0, 1], got 2", "pin: 2"},
        BadConfig{"robot output without an output",
                  sim_with("  kind: sim                 # sim | gpiod", "  kind: robot_output\n  pin: 0"), "valve.output",
                  "missing required key", ""},
        BadConfig{"gpio line on a robot output valve",
                  sim_with("  kind: sim                 # sim | gpiod",
                           "  kind: robot_output\n  output: standard\n  pin: 4\n  line: 17"),
                  "valve.line", "unknown key", "line: 17"},
        BadConfig{"dashboard port out of range", sim_with("  dashboard_port: 0 ", "  dashboard_port: 70000 "),
                  "arm.dashboard_port", "expected an integer in [0, 65535], got 70000", "dashboard_port: 70000"},
        BadConfig{"unlock not a boolean",
                  sim_with("  unlock_protective_stop: false", "  unlock_protective_stop: sometimes"),
                  "recovery.unlock_protective_stop", "expected true or false, got 'sometimes'",
                  "unlock_protective_stop: sometimes"},
        BadConfig{"dashboard timeout not positive",
                  sim_with("  dashboard_timeout_s: 1.0", "  dashboard_timeout_s: 0"), "recovery.dashboard_timeout_s",
                  "expected a number in [0.05, 30], got 0", "dashboard_timeout_s: 0"},
        BadConfig{"unknown recovery key",
                  sim_with("  dashboard_timeout_s: 1.0", "  dashboard_timeout_s: 1.0\n  unlock_estop: true"),
                  "recovery.unlock_estop", "unknown key", "unlock_estop: true"},
        BadConfig{"monitor without a stereo calibration",
                  sim_without_monitor() + "\nmonitor:\n  enabled: true\n  hand_stereo_file: hs.yaml\n", "monitor.stereo_file",
                  "expected the stereo calibration file", ""},
        BadConfig{"monitor thresholds inverted",
                  sim_without_monitor() + "\nmonitor:\n  rectified: true\n  focal_px: 500\n  baseline_m: 0.06\n  "
                               "ease_at_mm: 3\n  abort_at_mm: 2\n",
                  "monitor.abort_at_mm", "must exceed ease_at_mm (3 mm), got 2 mm", ""},
        BadConfig{"monitor matcher unknown", sim_without_monitor() + "\nmonitor:\n  matcher: census\n", "monitor.matcher",
                  "expected one of bm, sgbm, got 'census'", "matcher: census"},
        BadConfig{"monitor even block", sim_without_monitor() + "\nmonitor:\n  block_size_px: 10\n", "monitor.block_size_px",
                  "must be odd, got 10", ""},
        BadConfig{"syntax error", sim_with("  threshold:\n", "  threshold: [\n"), "", "YAML syntax error", ""},
        BadConfig{"empty file", "", "", "file is empty", ""},
        BadConfig{"top level is a list", "- 1\n- 2\n", "", "expected a YAML map at the top level", ""}),
    [](const ::testing::TestParamInfo<BadConfig>& info) {
      std::string n = info.param.name;
      for (char& c : n)
        if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
      return n;
    });

TEST(CellConfig, MonitorSectionIsOptionalAndReadWhenGiven) {
  EXPECT_FALSE(load_cell_config(source_dir() / "config" / "sim.yaml").monitor.enabled);
  TempDir dir;
  dir.write("hand_stereo.yaml", "");
  const auto c = load_cell_config(dir.write(
      "cell.yaml", sim_without_monitor() + "\nmonitor:\n  enabled: true\n  source: folders\n  left: l\n  right: r\n"
                                "  rectified: true\n  focal_px: 420\n  baseline_m: 0.06\n  cx_offset_px: 2\n"
                                "  hand_stereo_file: hand_stereo.yaml\n  roi_px: [10, 20, 100, 90]\n"
                                "  ease_at_mm: 1.5\n  abort_at_mm: 3.5\n  matcher: sgbm\n"));
  EXPECT_TRUE(c.monitor.enabled);
  EXPECT_EQ(c.monitor.source, softpick::StereoSourceKind::folders);
  EXPECT_EQ(c.monitor.left, (dir / "l").string()) << "folders resolve against the config's folder";
  EXPECT_TRUE(c.monitor.rectified);
  EXPECT_DOUBLE_EQ(c.monitor.focal_px, 420);
  EXPECT_DOUBLE_EQ(c.monitor.cx_offset_px, 2);
  EXPECT_EQ(c.monitor.hand_stereo_file, dir / "hand_stereo.yaml");
  EXPECT_EQ(c.monitor.roi_px[3], 90);
  EXPECT_DOUBLE_EQ(c.monitor.ease_at_mm, 1.5);
  EXPECT_EQ(c.monitor.matcher, "sgbm");
}

TEST(CellConfig, MissingFileIsAnError) {
  try {
    load_cell_config("/nonexistent/softpick/cell.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("/nonexistent/softpick/cell.yaml"));
    EXPECT_THAT(e.what(), HasSubstr("cannot open file"));
  }
}
