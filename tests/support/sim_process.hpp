#pragma once
// A program (softpick-sim, softpick) running in the background for a test: its
// standard output is collected as it comes, its standard error goes to a file,
// and it is stopped with a signal (SIGKILL on destruction if still running).
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <mutex>
#include <regex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace softpick::testing {

/// softpick-sim running in the background; its standard output is collected.
class SimProcess {
 public:
  SimProcess(const std::vector<std::string>& args, const std::filesystem::path& err_file) {
    int out[2];
    if (::pipe2(out, O_CLOEXEC) != 0) throw std::runtime_error("pipe");
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, out[1], STDOUT_FILENO);
    posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, err_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    std::vector<char*> argv;
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    const int rc = ::posix_spawn(&pid_, argv[0], &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    ::close(out[1]);
    if (rc != 0) {
      ::close(out[0]);
      throw std::runtime_error("posix_spawn failed");
    }
    reader_ = std::thread([this, fd = out[0]] {
      char buf[4096];
      for (;;) {
        const ssize_t n = ::read(fd, buf, sizeof buf);
        if (n <= 0) break;
        std::lock_guard lock(mu_);
        out_.append(buf, static_cast<std::size_t>(n));
      }
      ::close(fd);
    });
  }
  ~SimProcess() {
    if (pid_ > 0 && exit_code_ < 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
    if (reader_.joinable()) reader_.join();
  }

  std::string out() const {
    std::lock_guard lock(mu_);
    return out_;
  }
  /// The first match of `re` in the output within timeout_s; empty when none.
  std::smatch wait_for(const std::regex& re, double timeout_s) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(timeout_s));
    std::smatch m;
    while (std::chrono::steady_clock::now() < deadline) {
      text_ = out();
      if (std::regex_search(text_, m, re)) return m;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return {};
  }
  /// Whether the process is still running (reaps it, keeping its exit code, if not).
  bool running() {
    if (exit_code_ >= 0) return false;
    int status = 0;
    if (::waitpid(pid_, &status, WNOHANG) != pid_) return true;
    exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    if (reader_.joinable()) reader_.join();
    return false;
  }
  /// Sends `sig` and waits for the exit code (-1 if it does not exit in time).
  int stop(int sig, double timeout_s) {
    if (exit_code_ >= 0) return exit_code_;  // already reaped by running()
    ::kill(pid_, sig);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(timeout_s));
    while (std::chrono::steady_clock::now() < deadline) {
      int status = 0;
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
        if (reader_.joinable()) reader_.join();
        return exit_code_;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return -1;
  }

 private:
  pid_t pid_ = -1;
  int exit_code_ = -1;
  mutable std::mutex mu_;
  std::string out_;
  std::string text_;  // what wait_for's match points into
  std::thread reader_;
};


}  // namespace softpick::testing
