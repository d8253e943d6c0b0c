// Atomic file writes on a failing disk: a failed write, fsync, close or rename
// (simulated through the file I/O test seam) throws an Error naming the file and
// the system error, leaves the previous file as it was and no temporary behind.
#include "softpick/core/atomic_file.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "softpick/core/errors.hpp"
#include "support/file_faults.hpp"
#include "support/temp_dir.hpp"
#include "support/text_files.hpp"

namespace softpick {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;

// Everything in the folder but `keep`: temporaries left behind.
std::vector<std::string> others_in(const fs::path& dir, const fs::path& keep) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path() != keep) names.push_back(e.path().filename().string());
  return names;
}

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(AtomicFile, WritesAndReplaces) {
  testing::TempDir dir;
  const auto path = dir / "out.txt";
  write_file_atomically(path, "first\n");
  write_file_atomically(path, "second\n");
  EXPECT_EQ(testing::read_all(path), "second\n");
  EXPECT_THAT(others_in(dir.path(), path), ::testing::IsEmpty());
}

TEST(AtomicFile, FullDiskMidwayKeepsThePreviousFileAndNamesIt) {
  testing::TempDir dir;
  const auto path = dir / "report.json";
  write_file_atomically(path, "previous\n");
  std::size_t room = 10;
  testing::ScopedFileFaults faults(testing::write_fault(testing::disk_with_room(room)));
  const std::string msg = message_of([&] { write_file_atomically(path, std::string(1000, 'x')); });
  EXPECT_THAT(msg, HasSubstr(path.string()));
  EXPECT_THAT(msg, HasSubstr(std::strerror(ENOSPC)));
  EXPECT_EQ(testing::read_all(path), "previous\n");
  EXPECT_THAT(others_in(dir.path(), path), ::testing::IsEmpty());
}

TEST(AtomicFile, FailingFsyncKeepsThePreviousFileAndNamesIt) {
  testing::TempDir dir;
  const auto path = dir / "report.json";
  write_file_atomically(path, "previous\n");
  testing::ScopedFileFaults faults(testing::fsync_fault([](int) {
    errno = EIO;
    return -1;
  }));
  const std::string msg = message_of([&] { write_file_atomically(path, "new\n"); });
  EXPECT_THAT(msg, HasSubstr(path.string()));
  EXPECT_THAT(msg, HasSubstr(std::strerror(EIO)));
  EXPECT_EQ(testing::read_all(path), "previous\n");
  EXPECT_THAT(others_in(dir.path(), path), ::testing::IsEmpty());
}

TEST(AtomicFile, FailingCloseKeepsThePreviousFile) {
  testing::TempDir dir;
  const auto path = dir / "report.json";
  write_file_atomically(path, "previous\n");
  testing::ScopedFileFaults faults(testing::close_fault([](int) {
    errno = EDQUOT;  // how NFS reports a quota exceeded at write-back
    return -1;
  }));
  const std::string msg = message_of([&] { write_file_atomically(path, "new\n"); });
  EXPECT_THAT(msg, HasSubstr(path.string()));
  EXPECT_THAT(msg, HasSubstr(std::strerror(EDQUOT)));
  EXPECT_EQ(testing::read_all(path), "previous\n");
  EXPECT_THAT(others_in(dir.path(), path), ::testing::IsEmpty());
}

TEST(AtomicFile, FailingRenameKeepsThePreviousFileAndRemovesTheTemporary) {
  testing::TempDir dir;
  const auto path = dir / "report.json";
  write_file_atomically(path, "previous\n");
  testing::ScopedFileFaults faults(testing::rename_fault([](const char*, const char*) {
    errno = EROFS;
    return -1;
  }));
  const std::string msg = message_of([&] { write_file_atomically(path, "new\n"); });
  EXPECT_THAT(msg, HasSubstr(path.string()));
  EXPECT_THAT(msg, HasSubstr(std::strerror(EROFS)));
  EXPECT_EQ(testing::read_all(path), "previous\n");
  EXPECT_THAT(others_in(dir.path(), path), ::testing::IsEmpty());
}

TEST(AtomicFile, PathWriterWithFailingFsyncKeepsThePreviousFile) {
  // Path-based writers (cv::FileStorage, cv::imwrite) close their own file; the
  // fsync that follows is the first place a full disk can show.
  testing::TempDir dir;
  const auto path = dir / "calib.yaml";
  write_file_atomically(path, "previous\n");
  testing::ScopedFileFaults faults(testing::fsync_fault([](int) {
    errno = ENOSPC;
    return -1;
  }));
  const std::string msg = message_of([&] {
    replace_file_atomically(path, [](const fs::path& temp) { std::ofstream(temp) << "new\n"; });
  });
  EXPECT_THAT(msg, HasSubstr(path.string()));
  EXPECT_THAT(msg, HasSubstr(std::strerror(ENOSPC)));
  EXPECT_EQ(testing::read_all(path), "previous\n");
  EXPECT_THAT(others_in(dir.path(), path), ::testing::IsEmpty());
}

TEST(AtomicFile, FailedVerificationKeepsThePreviousFile) {
  testing::TempDir dir;
  const auto path = dir / "calib.yaml";
  write_file_atomically(path, "previous\n");
  const std::string msg = message_of([&] {
    replace_file_atomically(
        path, [](const fs::path& temp) { std::ofstream(temp) << "new\n"; },
        [&](const fs::path&) { throw Error("'" + path.string() + "' does not read back"); });
  });
  EXPECT_THAT(msg, HasSubstr(path.string()));
  EXPECT_EQ(testing::read_all(path), "previous\n");
  EXPECT_THAT(others_in(dir.path(), path), ::testing::IsEmpty());
}

}  // namespace
}  // namespace softpick
