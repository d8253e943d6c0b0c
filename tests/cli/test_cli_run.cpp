// `softpick run` as a user runs it: on the default (simulated) cell, with a
// report, a pick log, an operator stop by SIGINT and a malformed config.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <sstream>
#include <thread>

#include "support/run_command.hpp"
#include "support/temp_dir.hpp"
#include "support/text_files.hpp"

namespace softpick {
namespace {

using testing::run_command;
using testing::TempDir;
using testing::softpick_cli;

using testing::read_all;

std::vector<std::filesystem::path> pick_logs(const std::filesystem::path& dir) {
  std::vector<std::filesystem::path> out;
  if (!std::filesystem::exists(dir)) return out;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().filename().string().rfind("picks-", 0) == 0) out.push_back(e.path());
  return out;
}

int count_lines(const std::string& s) { return static_cast<int>(std::count(s.begin(), s.end(), '\n')); }

TEST(CliRun, PicksOnTheSimulatedCellAndWritesTheReport) {
  TempDir tmp;
  const auto report = tmp / "report.json";
  const auto r = run_command({softpick_cli(), "run", "--picks", "2", "--report", report.string(), "--log-dir",
                              (tmp / "logs").string()},
                             180);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("picks attempted 2"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("simulated cell (ground truth)"), std::string::npos) << r.out;
  const std::string json = read_all(report);
  for (const char* key : {"\"picks_attempted\":2", "\"picks_succeeded\"", "\"success_rate\"", "\"picks_per_min\"",
                          "\"cycle_s_median\"", "\"loc_err_mm_mean\"", "\"loc_err_mm_p95\"", "\"missed\"",
                          "\"dropped\"", "\"damaged\""})
    EXPECT_NE(json.find(key), std::string::npos) << key << " missing from " << json;
  const auto logs = pick_logs(tmp / "logs");
  ASSERT_EQ(logs.size(), 1u);
  const std::string lines = read_all(logs[0]);
  // Per attempt a write-ahead "started" line, then its end.
  EXPECT_EQ(count_lines(lines), 4) << lines;
  std::size_t started = 0;
  for (auto at = lines.find("\"outcome\":\"started\""); at != std::string::npos;
       at = lines.find("\"outcome\":\"started\"", at + 1))
    ++started;
  EXPECT_EQ(started, 2u) << lines;
  EXPECT_NE(lines.find("\"outcome\":\"placed\""), std::string::npos) << lines;
  EXPECT_TRUE(std::filesystem::exists(tmp / "logs" / "softpick.log"));
}

TEST(CliRun, SigintStopsTheArmVentsAndExitsZero) {
  TempDir tmp;
  const auto out_file = tmp / "out.txt";
  const auto log_dir = tmp / "logs";
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const int fd = open(out_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, STDOUT_FILENO);
    dup2(fd, STDERR_FILENO);
    const std::string cli = softpick_cli(), ld = log_dir.string();
    execl(cli.c_str(), cli.c_str(), "run", "--log-dir", ld.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  // Wait for the first pick to be logged, then press Ctrl-C.
  bool picked = false;
  for (int i = 0; i < 1200 && !picked; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    for (const auto& p : pick_logs(log_dir)) picked = picked || count_lines(read_all(p)) >= 1;
  }
  ASSERT_TRUE(picked) << read_all(out_file);
  kill(pid, SIGINT);
  int status = 0;
  for (int i = 0; i < 300; ++i) {
    if (waitpid(pid, &status, WNOHANG) == pid) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (i == 299) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      FAIL() << "softpick run did not stop within 30 s of SIGINT\n" << read_all(out_file);
    }
  }
  const std::string out = read_all(out_file);
  ASSERT_TRUE(WIFEXITED(status)) << out;
  EXPECT_EQ(WEXITSTATUS(status), 0) << out;
  EXPECT_NE(out.find("operator stop"), std::string::npos) << out;
  EXPECT_NE(out.find("stopped: arm stopped, valve vent"), std::string::npos) << out;
}

TEST(CliRun, MalformedConfigNamesFileAndKeyAndExitsTwo) {
  TempDir tmp;
  std::string text = read_all(std::filesystem::path(SOFTPICK_SOURCE_DIR) / "config" / "sim.yaml");
  const std::string row = "    - [60, 0.20]";
  ASSERT_NE(text.find(row), std::string::npos);
  text.replace(text.find(row), row.size(), "    - [60, fast]");
  // Keep the config's relative paths valid: a cell folder of links to the real ones.
  const std::filesystem::path src(SOFTPICK_SOURCE_DIR);
  std::filesystem::create_directories(tmp / "config");
  std::filesystem::create_directory_symlink(src / "firmware", tmp / "firmware");
  std::filesystem::create_directory_symlink(src / "calib", tmp / "calib");
  std::filesystem::create_directory_symlink(src / "config" / "scenes", tmp / "config" / "scenes");
  const auto bad = tmp / "config" / "bad.yaml";
  { std::ofstream(bad) << text; }
  const auto r = run_command({softpick_cli(), "run", "--config", bad.string(), "--log-dir", (tmp / "logs").string()}, 60);
  EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
  EXPECT_NE(r.err.find(bad.filename().string()), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("picking.grasp_table"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("row 0, element 1: expected a finite number"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace softpick
