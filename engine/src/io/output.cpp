#include "io/output.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>

#include <fmt/format.h>

#include "errors.hpp"

namespace fs = std::filesystem;

namespace rle::engine {
namespace {

// What cannot be opened is bad input (exit 2); what fails while being written, e.g. on a full
// disk, is a run-time failure (exit 1).
BadInput io_error(const fs::path& path, const std::string& what) {
  return BadInput(path.string() + ": " + what + ": " + std::strerror(errno));
}
RunFailure write_error(const fs::path& path) { return RunFailure(path.string() + ": cannot write: " + std::strerror(errno)); }

std::string json_escape(std::string_view s) {
  std::string out = "\"";
  for (char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) out += fmt::format("\\u{:04x}", c);
        else out += c;
    }
  }
  return out + "\"";
}

}  // namespace

void write_file_atomic(const fs::path& path, std::string_view content) {
  const fs::path tmp = path.string() + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw io_error(tmp, "cannot create");
  std::size_t done = 0;
  while (done < content.size()) {
    const ssize_t n = ::write(fd, content.data() + done, content.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      const int saved = errno;
      ::close(fd), ::unlink(tmp.c_str());
      errno = saved;
      throw write_error(path);
    }
    done += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    const int saved = errno;
    ::unlink(tmp.c_str());
    errno = saved;
    throw write_error(path);
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) throw write_error(path);
}

CsvFile::CsvFile(const fs::path& path, std::string_view header) : path_(path), file_(std::fopen(path.c_str(), "w")) {
  if (!file_) throw io_error(path, "cannot create");
  row(header);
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

CsvFile::CsvFile(const fs::path& path, std::int64_t size) : path_(path), file_(nullptr), size_(size) {
  cut_back(path, size);
  file_ = std::fopen(path.c_str(), "a");
  if (!file_) throw io_error(path, "cannot open");
}

CsvFile::~CsvFile() {
  if (file_) std::fclose(file_);
}

void CsvFile::row(std::string_view line) {
  if (std::fwrite(line.data(), 1, line.size(), file_) != line.size() || std::fputc('\n', file_) == EOF)
    throw write_error(path_);
  size_ += static_cast<std::int64_t>(line.size()) + 1;
}

void CsvFile::flush() {
  if (std::fflush(file_) != 0) throw write_error(path_);
}

void JsonWriter::prefix(std::string_view key) {
  if (!first_.empty()) {
    if (!first_.back()) out_ += ",";
    first_.back() = false;
    out_ += "\n" + std::string(2 * first_.size(), ' ');
  }
  if (!key.empty()) out_ += json_escape(key) + ": ";
}

JsonWriter& JsonWriter::open(std::string_view key, char bracket) {
  prefix(key);
  out_ += bracket;
  first_.push_back(true);
  return *this;
}

JsonWriter& JsonWriter::close(char bracket) {
  const bool empty = first_.back();
  first_.pop_back();
  if (!empty) out_ += "\n" + std::string(2 * first_.size(), ' ');
  out_ += bracket;
  if (first_.empty()) out_ += "\n";
  return *this;
}

JsonWriter& JsonWriter::field(std::string_view key, std::string_view value) {
  prefix(key);
  out_ += json_escape(value);
  return *this;
}

JsonWriter& JsonWriter::field(std::string_view key, double value) {
  prefix(key);
  out_ += std::isfinite(value) ? fmt::format("{}", value) : "null";
  return *this;
}

JsonWriter& JsonWriter::field(std::string_view key, std::int64_t value) {
  prefix(key);
  out_ += std::to_string(value);
  return *this;
}

JsonWriter& JsonWriter::field(std::string_view key, bool value) {
  prefix(key);
  out_ += value ? "true" : "false";
  return *this;
}

JsonWriter& JsonWriter::element(double value) { return field({}, value); }

}  // namespace rle::engine
