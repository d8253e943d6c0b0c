#pragma once
// Simulated disk faults for tests: installs softpick::detail's file I/O hooks
// while in scope and restores the previous ones after, so a failing assertion
// never leaves the next test writing to a "full disk".
#include <unistd.h>

#include <cerrno>
#include <cstddef>
#include <utility>

#include "softpick/core/atomic_file.hpp"

namespace softpick::testing {

class ScopedFileFaults {
 public:
  explicit ScopedFileFaults(detail::FileIoFaults faults)
      : previous_(detail::set_file_io_faults_for_testing(std::move(faults))) {}
  ~ScopedFileFaults() { detail::set_file_io_faults_for_testing(std::move(previous_)); }
  ScopedFileFaults(const ScopedFileFaults&) = delete;
  ScopedFileFaults& operator=(const ScopedFileFaults&) = delete;

 private:
  detail::FileIoFaults previous_;
};

// One hook each (designated initializers would leave the others to a warning).
inline detail::FileIoFaults write_fault(decltype(detail::FileIoFaults::write) hook) {
  detail::FileIoFaults f;
  f.write = std::move(hook);
  return f;
}
inline detail::FileIoFaults fsync_fault(decltype(detail::FileIoFaults::fsync) hook) {
  detail::FileIoFaults f;
  f.fsync = std::move(hook);
  return f;
}
inline detail::FileIoFaults close_fault(decltype(detail::FileIoFaults::close) hook) {
  detail::FileIoFaults f;
  f.close = std::move(hook);
  return f;
}
inline detail::FileIoFaults rename_fault(decltype(detail::FileIoFaults::rename) hook) {
  detail::FileIoFaults f;
  f.rename = std::move(hook);
  return f;
}
inline detail::FileIoFaults after_write_fault(decltype(detail::FileIoFaults::after_write) hook) {
  detail::FileIoFaults f;
  f.after_write = std::move(hook);
  return f;
}

/// A write hook for a disk that has `room` bytes left: writes up to the room
/// (a short write), then fails with ENOSPC, as write(2) does on a full filesystem.
/// `room` is shared so a test can "free space" by raising it.
inline auto disk_with_room(std::size_t& room) {
  return [&room](int fd, const void* data, std::size_t size) -> ssize_t {
    if (room == 0) {
      errno = ENOSPC;
      return -1;
    }
    const std::size_t n = size < room ? size : room;
    const ssize_t written = ::write(fd, data, n);
    if (written > 0) room -= static_cast<std::size_t>(written);
    return written;
  };
}

}  // namespace softpick::testing
