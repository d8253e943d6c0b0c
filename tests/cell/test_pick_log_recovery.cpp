// Pick-log recovery after a restart: an attempt with a "started" line and no end
// in any pick log of the folder is ended in the new log as interrupted, once;
// torn lines are skipped with a warning; attempt ids never collide across runs.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <fstream>
#include <set>
#include <string>
#include <vector>

#include "softpick/cell/pick_log.hpp"
#include "support/log_capture.hpp"
#include "support/temp_dir.hpp"
#include "support/text_files.hpp"

namespace softpick {
namespace {

using testing::read_lines;
using testing::TempDir;

PickRecord record(const std::string& id, const std::string& outcome, int fruit = 3) {
  PickRecord r;
  r.id = id;
  r.robot_time_s = 41.5;
  r.fruit_id = fruit;
  r.pixel = {320.5, 240.25};
  r.estimate_m = {0.1, -0.4, 0.03};
  GraspPlan plan;
  plan.track_id = fruit;
  plan.diameter_mm = 70;
  r.plan = plan;
  r.outcome = outcome;
  return r;
}

YAML::Node parse(const std::string& line) { return YAML::Load(line); }  // JSON is YAML

TEST(PickLogRecovery, StartedAndEndedAppendsNothing) {
  TempDir dir;
  {
    PickLog old(dir / "picks-20260101-000000.jsonl");
    const std::string a = old.next_attempt_id(), b = old.next_attempt_id();
    old.append(record(a, "started"));
    old.append(record(a, "placed"));
    old.append(record(a, "verified_missed"));  // a verdict on an ended attempt changes nothing
    old.append(record(b, "started"));
    old.append(record(b, "aborted"));
  }
  PickLog now(dir / "picks-20260101-000100.jsonl");
  EXPECT_TRUE(recover_interrupted_attempts(dir.path(), now).empty());
  EXPECT_TRUE(read_lines(now.path()).empty());
}

TEST(PickLogRecovery, StartedOnlyGetsOneInterruptedRecordWithItsId) {
  TempDir dir;
  std::string id;
  {
    PickLog old(dir / "picks-20260101-000000.jsonl");
    const std::string done = old.next_attempt_id();
    old.append(record(done, "started", 2));
    old.append(record(done, "placed", 2));
    id = old.next_attempt_id();
    old.append(record(id, "started", 5));  // killed here
  }
  testing::LogCapture log;
  PickLog now(dir / "picks-20260101-000100.jsonl");
  const auto found = recover_interrupted_attempts(dir.path(), now);
  ASSERT_EQ(found.size(), 1u);
  EXPECT_EQ(found[0].id, id);
  EXPECT_EQ(found[0].file, dir / "picks-20260101-000000.jsonl");
  EXPECT_TRUE(found[0].written);
  EXPECT_TRUE(log.contains(id)) << "the warning names the id";
  EXPECT_TRUE(log.contains("picks-20260101-000000.jsonl")) << "the warning names the file";

  const auto lines = read_lines(now.path());
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].rfind("{\"id\":\"" + id + "\"", 0), 0u) << "id is the first key: " << lines[0];
  const YAML::Node j = parse(lines[0]);
  EXPECT_EQ(j["id"].as<std::string>(), id);
  EXPECT_EQ(j["outcome"].as<std::string>(), kInterruptedOutcome);
  EXPECT_EQ(j["fruit_id"].as<int>(), 5);
  EXPECT_DOUBLE_EQ(j["pixel"][1].as<double>(), 240.25);
  EXPECT_DOUBLE_EQ(j["robot_time_s"].as<double>(), 41.5);

  // The next restart finds it ended (by the interrupted record): nothing more.
  PickLog later(dir / "picks-20260101-000200.jsonl");
  EXPECT_TRUE(recover_interrupted_attempts(dir.path(), later).empty());
  EXPECT_TRUE(read_lines(later.path()).empty());
}

TEST(PickLogRecovery, TornLastLineIsSkippedWithAWarning) {
  TempDir dir;
  std::string id, torn_id;
  const auto old_path = dir / "picks-20260101-000000.jsonl";
  {
    PickLog old(old_path);
    id = old.next_attempt_id();
    old.append(record(id, "started"));
    torn_id = old.next_attempt_id();
  }
  // Two torn tails as a crash in the middle of a write leaves them: one cut in a
  // string, one cut right after the plan object (it ends in '}' but is not whole).
  const std::string whole = PickLog::to_json_line(record(torn_id, "started"));
  const std::string after_plan = whole.substr(0, whole.find(",\"outcome\""));
  ASSERT_EQ(after_plan.back(), '}');
  {
    std::ofstream out(old_path, std::ios::app);
    out << after_plan << "\n" << whole.substr(0, 25);  // no newline: the last line
  }
  testing::LogCapture log;
  PickLog now(dir / "picks-20260101-000100.jsonl");
  std::vector<InterruptedAttempt> found;
  EXPECT_NO_THROW(found = recover_interrupted_attempts(dir.path(), now));
  ASSERT_EQ(found.size(), 1u);
  EXPECT_EQ(found[0].id, id);
  EXPECT_TRUE(log.contains("line 2 is not a whole record")) << "the line cut after the plan";
  EXPECT_TRUE(log.contains("line 3 is not a whole record")) << "the torn last line";
  EXPECT_EQ(read_lines(now.path()).size(), 1u);
}

TEST(PickLogRecovery, ForeignAndOldLinesAndOtherFilesAreLeftAlone) {
  TempDir dir;
  dir.write("picks-20250101-000000.jsonl",
            "not json at all\n"
            "{\"robot_time_s\":1,\"fruit_id\":1,\"outcome\":\"started\"}\n"  // before ids: nothing to recover
            "\n");
  dir.write("other.jsonl", "{\"id\":\"x-1\",\"outcome\":\"started\"}\n");  // not a pick log
  PickLog now(dir / "picks-20260101-000100.jsonl");
  // This run's own attempt in progress is never taken for an interrupted one.
  const std::string mine = now.next_attempt_id();
  now.append(record(mine, "started"));
  EXPECT_TRUE(recover_interrupted_attempts(dir.path(), now).empty());
  EXPECT_EQ(read_lines(now.path()).size(), 1u);
  EXPECT_NO_THROW(recover_interrupted_attempts(dir / "missing", now));
}

TEST(PickLogRecovery, IdsOfTwoRunsNeverCollide) {
  TempDir dir;
  std::set<std::string> ids;
  std::string run_a, run_b;
  {
    PickLog a(dir / "a.jsonl");
    PickLog b(dir / "b.jsonl");  // the same process, the same millisecond
    run_a = a.run_id();
    run_b = b.run_id();
    EXPECT_EQ(a.next_attempt_id(), run_a + "-1");
    for (int i = 0; i < 100; ++i) {
      ids.insert(a.next_attempt_id());
      ids.insert(b.next_attempt_id());
    }
  }
  EXPECT_NE(run_a, run_b);
  EXPECT_EQ(ids.size(), 200u);
  // Another process (a restart) at the same time: its pid tells it apart.
  int fds[2];
  ASSERT_EQ(::pipe(fds), 0);
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::close(fds[0]);
    PickLog c(dir / "c.jsonl");
    const std::string id = c.next_attempt_id();
    const ssize_t n = ::write(fds[1], id.data(), id.size());
    ::_exit(n == static_cast<ssize_t>(id.size()) ? 0 : 1);
  }
  ::close(fds[1]);
  std::string child_id;
  char buf[256];
  for (ssize_t n; (n = ::read(fds[0], buf, sizeof buf)) > 0;) child_id.append(buf, static_cast<std::size_t>(n));
  ::close(fds[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  ASSERT_FALSE(child_id.empty());
  EXPECT_EQ(child_id.find(std::to_string(pid)), child_id.find('-') + 1) << child_id;
  EXPECT_EQ(ids.count(child_id), 0u) << child_id;
  EXPECT_NE(child_id.rfind(run_a, 0), 0u);
}

}  // namespace
}  // namespace softpick
