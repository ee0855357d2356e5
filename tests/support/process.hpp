// Running the real `engine` binary and capturing what it says.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "temp_dir.hpp"

extern char** environ;

namespace rle::test {

struct Result {
  int code = -1;
  std::string out, err;
  // stderr as lines, without the trailing newline.
  std::vector<std::string> err_lines() const {
    std::vector<std::string> lines;
    std::size_t start = 0;
    while (start < err.size()) {
      auto end = err.find('\n', start);
      if (end == std::string::npos) end = err.size();
      lines.push_back(err.substr(start, end - start));
      start = end + 1;
    }
    return lines;
  }
};

inline std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// A signal to send while the engine runs: `after` seconds past the moment `written` (when given) is
// first written after the start. Waiting for a file the run writes (a checkpoint, a summary) puts
// the interruption at a point of the run's progress rather than of the clock, so that a slow
// (e.g. sanitized) engine is not interrupted before it has got anywhere.
struct Interrupt {
  int signal = 0;  // none
  double after = 0;
  std::filesystem::path written;
};

// Runs ENGINE (or `engine`) with `args` (no shell interpretation of the arguments), stdin closed.
// `shell` is shell text run before it, e.g. environment variables or `ulimit -f 100;`.
inline Result run_engine(const std::vector<std::string>& args, const std::string& shell = "",
                         const Interrupt& interrupt = {}, const std::string& engine = RLE_TEST_ENGINE) {
  namespace fs = std::filesystem;
  TempDir capture;
  std::string command = shell + " exec " + shell_quote(engine);
  for (const auto& a : args) command += " " + shell_quote(a);
  command +=
      " </dev/null >" + shell_quote((capture / "out").string()) + " 2>" + shell_quote((capture / "err").string());

  const auto start = fs::file_time_type::clock::now();
  std::vector<std::string> argv_s = {"sh", "-c", command};
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid;
  if (posix_spawn(&pid, "/bin/sh", nullptr, nullptr, argv.data(), environ) != 0) return {};

  int status = 0;
  pid_t done = 0;  // pid once reaped
  if (interrupt.signal) {
    auto written = [&] {
      std::error_code ec;
      return interrupt.written.empty() || fs::last_write_time(interrupt.written, ec) > start;
    };
    while ((done = waitpid(pid, &status, WNOHANG)) == 0) {
      if (written()) {
        std::this_thread::sleep_for(std::chrono::duration<double>(interrupt.after));
        kill(pid, interrupt.signal);
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }
  if (done <= 0 && waitpid(pid, &status, 0) != pid) return {};
  Result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  r.out = read_file(capture / "out");
  r.err = read_file(capture / "err");
  return r;
}

// An engine started in the background (stdin closed, its output in files): for tests of processes
// that race.
class Background {
 public:
  explicit Background(const std::vector<std::string>& args) {
    std::vector<std::string> argv_s = {RLE_TEST_ENGINE};
    argv_s.insert(argv_s.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& a : argv_s) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_addopen(&actions, 1, (output_ / "out").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addopen(&actions, 2, (output_ / "err").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (posix_spawn(&pid_, RLE_TEST_ENGINE, &actions, nullptr, argv.data(), environ) != 0) pid_ = -1;
    posix_spawn_file_actions_destroy(&actions);
  }
  ~Background() {
    if (pid_ > 0 && !reaped(false)) kill(pid_, SIGKILL), wait();
  }
  pid_t pid() const { return pid_; }
  // Until `file` exists (true), or the process ends first (false).
  bool wait_for(const std::filesystem::path& file) {
    while (!std::filesystem::exists(file)) {
      if (reaped(false)) return std::filesystem::exists(file);
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return true;
  }
  void signal(int s) const { kill(pid_, s); }
  Result wait() {
    reaped(true);
    return {WIFEXITED(status_) ? WEXITSTATUS(status_) : 128 + WTERMSIG(status_), read_file(output_ / "out"),
            read_file(output_ / "err")};
  }

 private:
  // Whether the process has ended (reaping it once), waiting for it if `block`.
  bool reaped(bool block) {
    if (!done_ && waitpid(pid_, &status_, block ? 0 : WNOHANG) == pid_) done_ = true;
    return done_;
  }
  TempDir output_;
  pid_t pid_ = -1;
  int status_ = 0;
  bool done_ = false;
};

}  // namespace rle::test
