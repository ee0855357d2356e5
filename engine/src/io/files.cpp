#include "io/files.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>

namespace fs = std::filesystem;

namespace rle::engine {

BadInput cannot_open(const fs::path& path, const std::string& what) {
  return BadInput(path.string() + ": " + what + ": " + std::strerror(errno));
}

RunFailure cannot_write(const fs::path& path) {
  return RunFailure(path.string() + ": cannot write: " + std::strerror(errno));
}

std::size_t write_fully(int fd, std::string_view data) {
  std::size_t done = 0;
  while (done < data.size()) {
    const ssize_t n = ::write(fd, data.data() + done, data.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) break;
    done += static_cast<std::size_t>(n);
  }
  return done;
}

void write_file_atomic(const fs::path& path, std::string_view content) {
  const fs::path tmp = path.string() + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw cannot_open(tmp, "cannot create");
  bool written = write_fully(fd, content) == content.size() && ::fsync(fd) == 0;
  int error = errno;
  if (::close(fd) != 0 && written) {
    written = false;
    error = errno;
  }
  if (!written) {
    ::unlink(tmp.c_str());
    errno = error;
    throw cannot_write(path);
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) throw cannot_write(path);
}

std::string read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw BadInput(path.string() + ": cannot read");
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void cut_back(const fs::path& path, std::int64_t size) {
  std::error_code ec;
  const auto actual = fs::file_size(path, ec);
  if (ec || static_cast<std::int64_t>(actual) < size)
    throw BadInput(path.string() + ": shorter than the checkpoint says (" + std::to_string(size) + " bytes)");
  fs::resize_file(path, static_cast<std::uintmax_t>(size), ec);
  if (ec) throw BadInput(path.string() + ": cannot cut back to the checkpoint: " + ec.message());
}

fs::path engine_directory() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::path() : exe.parent_path();
}

fs::path share_directory() { return (engine_directory() / ".." / "share" / "rle").lexically_normal(); }

}  // namespace rle::engine
