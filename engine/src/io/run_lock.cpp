#include "io/run_lock.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

#include "errors.hpp"
#include "io/files.hpp"
#include "io/run_files.hpp"

namespace fs = std::filesystem;

namespace rle::engine {
namespace {

// The PID written into an open lock file, if it holds one.
std::optional<long> pid_in(int fd) {
  char buffer[32] = {};
  const ssize_t n = ::pread(fd, buffer, sizeof buffer - 1, 0);
  if (n <= 0) return std::nullopt;
  char* end = nullptr;
  const long pid = std::strtol(buffer, &end, 10);
  return pid > 0 ? std::optional<long>(pid) : std::nullopt;
}

std::string holder_text(std::optional<long> pid) {
  return pid ? "process " + std::to_string(*pid) : std::string("another process");
}

}  // namespace

RunLock::RunLock(const fs::path& run_dir) {
  if (!fs::is_directory(run_dir)) throw BadInput(run_dir.string() + ": not a run directory (no such directory)");
  const fs::path file = RunFiles(run_dir).lock();
  fd_ = ::open(file.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw cannot_open(file, "cannot open the run's lock");
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int error = errno;
    const auto pid = pid_in(fd_);
    ::close(fd_);
    if (error == EWOULDBLOCK)
      throw BadInput("run directory " + run_dir.string() + " is being written by " + holder_text(pid) +
                     " (one writer at a time: wait for it, or stop it)");
    errno = error;
    throw cannot_open(file, "cannot lock");
  }
  const std::string pid = std::to_string(::getpid()) + "\n";
  if (::ftruncate(fd_, 0) != 0 || ::pwrite(fd_, pid.data(), pid.size(), 0) != static_cast<ssize_t>(pid.size())) {
    const int error = errno;
    ::close(fd_);
    errno = error;
    throw cannot_write(file);
  }
}

RunLock::~RunLock() { ::close(fd_); }  // closing releases the lock

std::optional<long> RunLock::holder(const fs::path& run_dir) {
  const int fd = ::open(RunFiles(run_dir).lock().c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return std::nullopt;
  std::optional<long> pid;
  if (::flock(fd, LOCK_SH | LOCK_NB) != 0 && errno == EWOULDBLOCK) pid = pid_in(fd).value_or(0);
  ::close(fd);
  return pid;
}

}  // namespace rle::engine
