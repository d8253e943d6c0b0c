#include "softpick/core/atomic_file.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <stdio.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <memory>
#include <mutex>

#include "softpick/core/errors.hpp"

namespace softpick {
namespace fs = std::filesystem;

namespace detail {
namespace {

std::string errno_text(int err) { return std::strerror(err); }

// The installed test hooks. Copied out under the mutex for each call so a test
// that swaps them never races a call in flight.
std::mutex faults_mutex;
std::shared_ptr<const FileIoFaults> installed_faults;

std::shared_ptr<const FileIoFaults> current_faults() {
  std::lock_guard lock(faults_mutex);
  return installed_faults;
}

}  // namespace

FileIoFaults set_file_io_faults_for_testing(FileIoFaults faults) {
  auto next = std::make_shared<const FileIoFaults>(std::move(faults));
  std::lock_guard lock(faults_mutex);
  FileIoFaults previous = installed_faults ? *installed_faults : FileIoFaults{};
  installed_faults = std::move(next);
  return previous;
}

ssize_t file_write(int fd, const void* data, std::size_t size) {
  if (const auto f = current_faults(); f && f->write) return f->write(fd, data, size);
  return ::write(fd, data, size);
}

int file_fsync(int fd) {
  if (const auto f = current_faults(); f && f->fsync) return f->fsync(fd);
  return ::fsync(fd);
}

int file_close(int fd) {
  if (const auto f = current_faults(); f && f->close) {
    // The fd is released either way, as close(2) releases it even when it fails.
    const int saved_errno = errno;
    const int rc = f->close(fd);
    const int hook_errno = errno;
    ::close(fd);
    errno = rc != 0 ? hook_errno : saved_errno;
    return rc;
  }
  return ::close(fd);
}

int file_rename(const char* from, const char* to) {
  if (const auto f = current_faults(); f && f->rename) return f->rename(from, to);
  return ::rename(from, to);
}

void file_after_write(const fs::path& temp) {
  if (const auto f = current_faults(); f && f->after_write) f->after_write(temp);
}

fs::path temporary_sibling(const fs::path& path) {
  static std::atomic<unsigned> counter{0};
  const fs::path parent = path.has_parent_path() ? path.parent_path() : fs::path(".");
  std::error_code ec;
  fs::create_directories(parent, ec);
  if (ec) throw Error(fmt::format("cannot create folder '{}': {}", parent.string(), ec.message()));
  // ".name.tmp-PID-N.ext": hidden, unique per process and call, same suffix.
  return parent / fmt::format(".{}.tmp-{}-{}{}", path.stem().string(), ::getpid(), counter++,
                              path.extension().string());
}

void sync_temporary(const fs::path& temp, const fs::path& path) {
  // A path-based writer (cv::FileStorage, cv::imwrite) closed its own descriptor;
  // the data reach the disk only with this fsync, and a full disk on a filesystem
  // with delayed allocation is reported only here.
  const int fd = ::open(temp.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    const int err = errno;
    if (err == ENOENT) throw Error(fmt::format("writing '{}' produced no file", path.string()));
    throw Error(fmt::format("cannot write '{}': cannot reopen the temporary '{}' to flush it: {}", path.string(),
                            temp.string(), errno_text(err)));
  }
  if (file_fsync(fd) != 0) {
    const int err = errno;
    file_close(fd);
    throw Error(fmt::format("cannot write '{}': flushing it to disk failed: {}", path.string(), errno_text(err)));
  }
  if (file_close(fd) != 0)
    throw Error(fmt::format("cannot write '{}': closing it failed: {}", path.string(), errno_text(errno)));
}

void rename_temporary(const fs::path& temp, const fs::path& path) {
  if (file_rename(temp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    throw Error(fmt::format("cannot write '{}': renaming the temporary '{}' over it failed: {}", path.string(),
                            temp.string(), errno_text(err)));
  }
  // Best effort: the rename is durable only once the folder is synced, but some
  // filesystems refuse to open or sync a folder, and the new file is in place
  // either way; failing here would report a write that did happen as failed.
  const fs::path parent = path.has_parent_path() ? path.parent_path() : fs::path(".");
  const int fd = ::open(parent.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd >= 0) {
    [[maybe_unused]] const int synced = ::fsync(fd);
    ::close(fd);
  }
}

void commit_temporary(const fs::path& temp, const fs::path& path) {
  sync_temporary(temp, path);
  rename_temporary(temp, path);
}

void discard_temporary(const fs::path& temp) noexcept {
  std::error_code ec;
  fs::remove(temp, ec);
}

}  // namespace detail

void write_file_atomically(const fs::path& path, std::string_view content) {
  const auto temp = detail::temporary_sibling(path);
  int fd = -1;
  try {
    fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0)
      throw Error(fmt::format("cannot write '{}': cannot create the temporary '{}': {}", path.string(), temp.string(),
                              detail::errno_text(errno)));
    std::size_t done = 0;
    while (done < content.size()) {
      const ssize_t n = detail::file_write(fd, content.data() + done, content.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        // write() returning 0 for a non-empty buffer makes no progress: treat it as a full disk.
        const int err = n == 0 ? ENOSPC : errno;
        throw Error(fmt::format("cannot write '{}': {} of {} bytes written: {}", path.string(), done, content.size(),
                                detail::errno_text(err)));
      }
      done += static_cast<std::size_t>(n);
    }
    if (detail::file_fsync(fd) != 0)
      throw Error(fmt::format("cannot write '{}': flushing it to disk failed: {}", path.string(),
                              detail::errno_text(errno)));
    const int closing = std::exchange(fd, -1);
    // NFS and some FUSE filesystems report a failed write-back only on close.
    if (detail::file_close(closing) != 0)
      throw Error(fmt::format("cannot write '{}': closing it failed: {}", path.string(), detail::errno_text(errno)));
    detail::rename_temporary(temp, path);
  } catch (...) {
    if (fd >= 0) ::close(fd);
    detail::discard_temporary(temp);
    throw;
  }
}

}  // namespace softpick
