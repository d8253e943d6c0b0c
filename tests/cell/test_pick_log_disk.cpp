// The pick log on a full disk: a record is in the file whole or not at all, the
// records lost are counted and logged with the file's name and the system error,
// append() never throws, and the first record once there is room again is whole.
//
// Two ways to fill the disk without root: RLIMIT_FSIZE (the kernel itself cuts a
// write short at the limit and fails the next one with EFBIG, exactly what a
// filesystem running out of space does with ENOSPC), and the file I/O test seam.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/resource.h>

#include <csignal>
#include <cstring>
#include <string>
#include <vector>

#include "softpick/cell/pick_log.hpp"
#include "support/file_faults.hpp"
#include "support/log_capture.hpp"
#include "support/temp_dir.hpp"
#include "support/text_files.hpp"

namespace softpick {
namespace {
using ::testing::ElementsAre;

PickRecord record(int id) {
  PickRecord r;
  r.robot_time_s = 10.0 + id;
  r.wall_time = "2026-01-02T03:04:05.678Z";  // fixed, so each line is known in advance
  r.fruit_id = id;
  r.pixel = {320.5, 240.25};
  r.estimate_m = {0.1, -0.4, 0.03};
  r.outcome = "grasped";
  r.state_s = {{"APPROACH", 0.75}, {"GRASP", 0.5}};
  return r;
}

std::string line(int id) { return PickLog::to_json_line(record(id)); }

// Limits the size of any file this process writes, as a full disk would, and
// lifts the limit again on destruction. SIGXFSZ is ignored meanwhile so the write
// fails with EFBIG instead of killing the test.
class FileSizeLimit {
 public:
  FileSizeLimit() {
    ::getrlimit(RLIMIT_FSIZE, &original_);
    previous_handler_ = std::signal(SIGXFSZ, SIG_IGN);
  }
  ~FileSizeLimit() {
    ::setrlimit(RLIMIT_FSIZE, &original_);
    std::signal(SIGXFSZ, previous_handler_);
  }
  void set(std::uintmax_t bytes) {
    rlimit l = original_;
    l.rlim_cur = static_cast<rlim_t>(bytes);
    ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &l), 0) << std::strerror(errno);
  }
  void lift() { ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &original_), 0); }

 private:
  rlimit original_{};
  void (*previous_handler_)(int) = SIG_DFL;
};

TEST(PickLogDisk, FullDiskMidRecordLeavesOnlyWholeLines) {
  testing::TempDir dir;
  const auto path = dir / "picks.jsonl";
  testing::LogCapture logs;
  FileSizeLimit limit;
  PickLog log(path);
  ASSERT_TRUE(log.append(record(1)));
  ASSERT_TRUE(log.append(record(2)));
  const auto size = std::filesystem::file_size(path);

  // Room for half of record 3: the kernel writes that half and refuses the rest.
  limit.set(size + line(3).size() / 2);
  bool ok = true;
  EXPECT_NO_THROW(ok = log.append(record(3)));
  EXPECT_FALSE(ok);
  EXPECT_NO_THROW(ok = log.append(record(4)));
  EXPECT_FALSE(ok);
  EXPECT_EQ(std::filesystem::file_size(path), size) << "a partial record was left in the file";

  limit.lift();  // space is back
  EXPECT_TRUE(log.append(record(5)));
  EXPECT_THAT(testing::read_lines(path), ElementsAre(line(1), line(2), line(5)));
  EXPECT_EQ(log.failed_records(), 2u);
  EXPECT_TRUE(logs.contains(path.string())) << "the warning names the file";
  EXPECT_TRUE(logs.contains(std::strerror(EFBIG))) << "the warning gives the system error";
}

TEST(PickLogDisk, EnospcMidwayIsCountedAndTheNextRecordIsWhole) {
  testing::TempDir dir;
  const auto path = dir / "picks.jsonl";
  testing::LogCapture logs;
  PickLog log(path);
  ASSERT_TRUE(log.append(record(1)));
  std::size_t room = line(2).size() / 3;
  {
    testing::ScopedFileFaults faults(testing::write_fault(testing::disk_with_room(room)));
    EXPECT_FALSE(log.append(record(2)));  // a short write, then ENOSPC
    EXPECT_FALSE(log.append(record(3)));  // ENOSPC at once
    room = 1 << 20;                       // space is back
    EXPECT_TRUE(log.append(record(4)));
  }
  EXPECT_THAT(testing::read_lines(path), ElementsAre(line(1), line(4)));
  EXPECT_EQ(log.failed_records(), 2u);
  EXPECT_TRUE(logs.contains(path.string()));
  EXPECT_TRUE(logs.contains(std::strerror(ENOSPC)));
}

TEST(PickLogDisk, FailedSyncTakesTheRecordBack) {
  // After a failed fsync it is unknown what reached the disk; the record is
  // counted as lost, so it must not stay in the file either.
  testing::TempDir dir;
  const auto path = dir / "picks.jsonl";
  testing::LogCapture logs;
  PickLog log(path);
  ASSERT_TRUE(log.append(record(1)));
  {
    testing::ScopedFileFaults faults(testing::fsync_fault([](int) {
      errno = EIO;
      return -1;
    }));
    EXPECT_FALSE(log.append(record(2)));
  }
  EXPECT_TRUE(log.append(record(3)));
  EXPECT_THAT(testing::read_lines(path), ElementsAre(line(1), line(3)));
  EXPECT_EQ(log.failed_records(), 1u);
  EXPECT_TRUE(logs.contains(std::strerror(EIO)));
}

TEST(PickLogDisk, DevFullNeverThrowsAndCountsEveryRecord) {
  // /dev/full opens but refuses every write with ENOSPC.
  ASSERT_TRUE(std::filesystem::exists("/dev/full"));
  testing::LogCapture logs;
  PickLog log("/dev/full");
  for (int i = 1; i <= 3; ++i) EXPECT_NO_THROW(EXPECT_FALSE(log.append(record(i))));
  EXPECT_EQ(log.failed_records(), 3u);
  EXPECT_TRUE(logs.contains("/dev/full"));
}

}  // namespace
}  // namespace softpick
