// `softpick arm …` and `softpick valve …` as an integrator runs them while
// commissioning, against the simulated cell the default config starts in-process.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>

#include "support/run_command.hpp"
#include "support/temp_dir.hpp"

using ::testing::HasSubstr;
using namespace softpick::testing;

namespace {
std::string sim_config() { return (source_dir() / "config" / "sim.yaml").string(); }

std::string config_with(const TempDir& dir, const std::string& from, const std::string& to) {
  std::ifstream in(sim_config());
  std::string s((std::istreambuf_iterator<char>(in)), {});
  const auto pos = s.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  s.replace(pos, from.size(), to);
  // Keep the relative paths valid: write next to the shipped config's folder layout.
  const auto path = dir / "config" / "cell.yaml";
  std::filesystem::create_directories(path.parent_path());
  std::filesystem::create_directories(dir / "calib");
  std::filesystem::create_directories(dir / "firmware");
  for (const char* f : {"calib/sim_intrinsics.yaml", "calib/sim_handeye.yaml", "firmware/softpick.script"})
    std::filesystem::copy_file(source_dir() / f, dir / f, std::filesystem::copy_options::overwrite_existing);
  std::ofstream(path) << s;
  return path.string();
}
}  // namespace

TEST(CliArm, StatusJsonOnTheSimulatedCell) {
  auto r = run_command({softpick_cli(), "arm", "status", "--config", sim_config(), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* key : {"\"controller_version\":\"5.15.0.0\"", "\"tcp_pose\":[", "\"q\":[", "\"robot_mode\":\"RUNNING\"",
                          "\"safety_mode\":\"NORMAL\"", "\"runtime_state\":"})
    EXPECT_THAT(r.out, HasSubstr(key));
  EXPECT_THAT(r.out, HasSubstr("\"tcp_pose\":[-0.06,-0.4,0.62"));  // the config's look pose, where the sim starts
}

TEST(CliArm, StatusOverModbus) {
  auto r = run_command({softpick_cli(), "arm", "status", "--config", sim_config(), "--link", "modbus"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("link:               modbus 127.0.0.1:"));
  EXPECT_THAT(r.out, HasSubstr("tcp pose [m, rad]:  [-0.06000, -0.40000, 0.62000"));
}

TEST(CliArm, MoveReachesThePose) {
  auto r = run_command({softpick_cli(), "arm", "move", "--config", sim_config(), "--pose=0.05,-0.42,0.40,3.14159265,0,0",
                        "--speed-m-s", "0.3"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("reached [0.05000, -0.42000, 0.40000"));
}

TEST(CliArm, MoveOutsideTheWorkspaceIsRefusedBeforeSending) {
  auto r = run_command({softpick_cli(), "arm", "move", "--config", sim_config(), "--pose=0.05,-0.42,1.2,3.14159265,0,0"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("outside the workspace box"));
  EXPECT_THAT(r.err, HasSubstr("1.2000"));
}

TEST(CliArm, UnreachableControllerIsAClearError) {
  auto r = run_command({softpick_cli(), "arm", "status", "--config", sim_config(), "--host", "127.0.0.1", "--port", "9"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("127.0.0.1:9"));
}

TEST(CliArm, StopIsAccepted) {
  auto r = run_command({softpick_cli(), "arm", "stop", "--config", sim_config()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("stop sent"));
}

TEST(CliValve, PulseInflateVentOnTheSimValve) {
  for (std::vector<std::string> args : {std::vector<std::string>{"pulse", "20"}, {"inflate", "10"}, {"vent"}}) {
    std::vector<std::string> argv = {softpick_cli(), "valve", "--config", sim_config()};
    argv.insert(argv.end(), args.begin(), args.end());
    auto r = run_command(argv);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_THAT(r.out, HasSubstr("sim valve"));
  }
}

TEST(CliValve, MissingGpioChipNamesChipAndLine) {
  TempDir dir;
  const auto cfg = config_with(dir, "  kind: sim                 # sim | gpiod",
                               "  kind: gpiod\n  chip: gpiochip-softpick-missing\n  line: 23");
  auto r = run_command({softpick_cli(), "valve", "--config", cfg, "pulse", "10"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("gpiochip-softpick-missing"));
  EXPECT_THAT(r.err, HasSubstr("23"));
}
