// The recording session's plan files (plans.jsonl, plan_context.csv), written
// on the SessionWriter's own thread (issue 15, defect 8): every frame is written
// whole on a good disk; on a full one the loss is logged with its reason and
// counted, and submit() never throws or waits.
#include <gtest/gtest.h>

#include <filesystem>

#include "softpick/cell/session_writer.hpp"
#include "support/log_capture.hpp"
#include "support/temp_dir.hpp"
#include "support/text_files.hpp"

namespace softpick {
namespace {

FrameResult frame(double t_s) {
  FrameResult r;
  r.robot_time_s = t_s;
  return r;
}

PlanContext context(double t_s) {
  PlanContext c;
  c.now_s = t_s;
  c.from = {0.1, -0.4, 0.6, 3.14, 0, 0};
  return c;
}

TEST(SessionWriter, WritesOneLinePerFrameInOrder) {
  testing::TempDir dir;
  {
    SessionWriter w(dir.path());
    for (int i = 0; i < 50; ++i) w.submit(frame(i * 0.1), static_cast<std::uint64_t>(i), context(i * 0.1));
    w.close();
    EXPECT_EQ(w.frames_lost(), 0u);
  }
  const auto plans = testing::read_lines(dir.path() / "plans.jsonl");
  const auto contexts = testing::read_lines(dir.path() / "plan_context.csv");
  ASSERT_EQ(plans.size(), 50u);
  ASSERT_EQ(contexts.size(), 51u);  // the header, then one line per frame
  EXPECT_EQ(contexts[0], plan_context_csv_header());
  for (std::size_t i = 0; i < 50; ++i) {
    EXPECT_EQ(plans[i], frame_result_json(frame(static_cast<double>(i) * 0.1), i));
    EXPECT_EQ(contexts[i + 1], plan_context_csv_line(i, context(static_cast<double>(i) * 0.1)));
  }
}

// plans.jsonl on /dev/full (every write fails with ENOSPC): nothing throws,
// every frame is counted lost, and the log says why, naming the folder.
TEST(SessionWriter, AFullDiskIsCountedAndLoggedNeverThrown) {
  ASSERT_TRUE(std::filesystem::exists("/dev/full")) << "Linux provides /dev/full; this test needs it";
  testing::TempDir dir;
  std::filesystem::create_symlink("/dev/full", dir.path() / "plans.jsonl");
  testing::LogCapture logs;
  std::uint64_t lost = 0;
  {
    SessionWriter w(dir.path());
    for (int i = 0; i < 20; ++i) EXPECT_NO_THROW(w.submit(frame(i), static_cast<std::uint64_t>(i), context(i)));
    w.close();
    lost = w.frames_lost();
  }
  EXPECT_EQ(lost, 20u);
  EXPECT_TRUE(logs.contains("No space left on device"));
  EXPECT_TRUE(logs.contains(dir.path().string()));
  EXPECT_TRUE(logs.contains("the plans of 20 frames were not written"));
}

}  // namespace
}  // namespace softpick
