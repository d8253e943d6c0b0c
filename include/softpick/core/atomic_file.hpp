#pragma once
// Atomic writes: calibration, reports and records are written to a temporary file
// in the destination's folder, flushed to disk, then renamed over the destination,
// so a crash leaves either the old file or the new one, never half of one. A full
// disk is a failure like any other: every write, fsync, close and rename result is
// checked, the temporary is removed and the destination keeps its old content.
#include <sys/types.h>

#include <cstddef>
#include <filesystem>
#include <functional>
#include <string_view>
#include <utility>

namespace softpick {

/// Writes `content` to `path` atomically. Creates missing parent folders.
/// Throws softpick::Error naming the path and the system error on failure; the
/// previous file, if any, is then left as it was.
void write_file_atomically(const std::filesystem::path& path, std::string_view content);

/// Atomically replaces `path` with a file produced by `writer(temp_path)`, for
/// writers that need a path (cv::FileStorage, cv::imwrite). The temporary file
/// keeps the destination's extension so format detection by suffix still works.
template <typename Writer>
void replace_file_atomically(const std::filesystem::path& path, Writer&& writer);

/// As above, then `verify(temp_path)` after the temporary is on disk and before it
/// replaces `path`: for writers that report no errors themselves (cv::FileStorage
/// ignores a failed fclose, so a full disk leaves a truncated file without a word),
/// verify re-reads the file and throws when it is not what was meant to be written.
template <typename Writer, typename Verifier>
void replace_file_atomically(const std::filesystem::path& path, Writer&& writer, Verifier&& verify);

namespace detail {
std::filesystem::path temporary_sibling(const std::filesystem::path& path);
/// fsync()s the finished temporary; throws Error naming `path` on failure.
void sync_temporary(const std::filesystem::path& temp, const std::filesystem::path& path);
/// Renames temp over path, then syncs the folder (best effort).
void rename_temporary(const std::filesystem::path& temp, const std::filesystem::path& path);
/// sync_temporary + rename_temporary.
void commit_temporary(const std::filesystem::path& temp, const std::filesystem::path& path);
void discard_temporary(const std::filesystem::path& temp) noexcept;

// ---- test seam ------------------------------------------------------------------
// A full disk cannot be produced on demand without root (and CI's tmpfs is not
// ours to fill), so the system calls that put softpick's files on disk (atomic
// writes and the pick log) go through these wrappers, which a test can redirect.
// A hook returns what the system call would (and sets errno); an empty hook means
// the real call. Not for production use: install before, and clear after, the
// code under test runs.
struct FileIoFaults {
  std::function<ssize_t(int fd, const void* data, std::size_t size)> write;
  std::function<int(int fd)> fsync;
  std::function<int(int fd)> close;
  std::function<int(const char* from, const char* to)> rename;
  /// Called with the temporary file once a path-based writer has finished with it,
  /// before it is verified and renamed (e.g. to truncate it as a full disk would).
  std::function<void(const std::filesystem::path& temp)> after_write;
};
/// Installs `faults` (all empty = the real system calls) and returns the previous set.
FileIoFaults set_file_io_faults_for_testing(FileIoFaults faults);

ssize_t file_write(int fd, const void* data, std::size_t size);
int file_fsync(int fd);
int file_close(int fd);
int file_rename(const char* from, const char* to);
void file_after_write(const std::filesystem::path& temp);
}  // namespace detail

template <typename Writer, typename Verifier>
void replace_file_atomically(const std::filesystem::path& path, Writer&& writer, Verifier&& verify) {
  const auto temp = detail::temporary_sibling(path);
  try {
    writer(temp);
    detail::file_after_write(temp);
    detail::sync_temporary(temp, path);
    verify(temp);
    detail::rename_temporary(temp, path);
  } catch (...) {
    detail::discard_temporary(temp);
    throw;
  }
}

template <typename Writer>
void replace_file_atomically(const std::filesystem::path& path, Writer&& writer) {
  replace_file_atomically(path, std::forward<Writer>(writer), [](const std::filesystem::path&) {});
}

}  // namespace softpick
