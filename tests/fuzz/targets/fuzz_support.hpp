#pragma once
// Shared helpers of the libFuzzer targets (tests/fuzz/targets/fuzz_*.cpp).
//
// The contract every target checks: whatever the bytes, the parser returns or
// throws softpick::Error (or a subclass). Any other exception escaping is a
// finding: FUZZ_GUARD reports it and aborts so libFuzzer records the input.
// Crashes, hangs, leaks and UB are caught by libFuzzer and the sanitizers.
// SOFTPICK_FUZZ_VERBOSE=1 prints each softpick::Error caught.
#include <signal.h>
#include <unistd.h>

#include <cerrno>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>
#include <typeinfo>

#include "softpick/core/errors.hpp"

namespace softpick::fuzz {

/// Aborts with a message (an invariant the parser promised does not hold).
[[noreturn]] inline void fail(const char* what) {
  std::fprintf(stderr, "fuzz invariant violated: %s\n", what);
  std::abort();
}

#define FUZZ_CHECK(cond)                                         \
  do {                                                           \
    if (!(cond)) ::softpick::fuzz::fail(#cond " (" __FILE__ ")"); \
  } while (0)

/// Runs `body`; softpick::Error is the expected outcome of bad input, anything
/// else aborts naming the exception type.
template <typename F>
void guard(F&& body) {
  try {
    body();
  } catch (const softpick::Error& e) {
    // A clean, documented rejection. SOFTPICK_FUZZ_VERBOSE=1 prints it (to see
    // what a seed or a reproducer is rejected for).
    static const bool verbose = std::getenv("SOFTPICK_FUZZ_VERBOSE") != nullptr;
    if (verbose) std::fprintf(stderr, "softpick error: %s\n", e.what());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "non-softpick exception escaped: %s: %s\n", typeid(e).name(), e.what());
    std::abort();
  } catch (...) {
    std::fprintf(stderr, "non-std exception escaped\n");
    std::abort();
  }
}

/// A private scratch folder per fuzzing process, /tmp/softpick-fuzz-<pid>.
/// libFuzzer leaves with _Exit (no destructors run), so each process removes the
/// folders of processes that no longer exist instead of its own at exit.
inline const std::filesystem::path& scratch_dir() {
  static const std::filesystem::path dir = [] {
    namespace fs = std::filesystem;
    const fs::path tmp = fs::temp_directory_path();
    const std::string prefix = "softpick-fuzz-";
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(tmp, ec)) {
      const std::string name = e.path().filename().string();
      if (name.rfind(prefix, 0) != 0) continue;
      const std::string digits = name.substr(prefix.size());
      if (digits.empty() || digits.find_first_not_of("0123456789") != std::string::npos || digits.size() > 9)
        continue;
      const auto pid = static_cast<pid_t>(std::stol(digits));
      if (::kill(pid, 0) != 0 && errno == ESRCH) fs::remove_all(e.path(), ec);
    }
    const fs::path p = tmp / (prefix + std::to_string(::getpid()));
    fs::remove_all(p, ec);
    fs::create_directories(p, ec);
    if (ec) fail("cannot create the scratch folder");
    return p;
  }();
  return dir;
}

/// Writes the bytes to `name` in the scratch folder and returns its path.
inline std::filesystem::path write_file(const std::string& name, const std::uint8_t* data, std::size_t size) {
  const auto path = scratch_dir() / name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  out.close();
  if (!out) fail("cannot write the scratch file");
  return path;
}

}  // namespace softpick::fuzz
