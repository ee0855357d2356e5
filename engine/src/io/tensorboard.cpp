#include "io/tensorboard.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <array>
#include <bit>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <fstream>
#include <iterator>
#include <utility>

#include <fmt/format.h>

#include "io/files.hpp"
#include "io/utf8.hpp"

namespace fs = std::filesystem;

namespace rle::engine {
namespace {

// Slicing-by-8 tables: kCrcTables[k][b] is the CRC of byte b followed by k zero bytes.
constexpr auto kCrcTables = [] {
  std::array<std::array<std::uint32_t, 256>, 8> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int bit = 0; bit < 8; ++bit) c = (c >> 1) ^ (0x82F63B78u & (0u - (c & 1u)));
    t[0][i] = c;
  }
  for (std::size_t i = 0; i < 256; ++i)
    for (std::size_t k = 1; k < 8; ++k) t[k][i] = (t[k - 1][i] >> 8) ^ t[0][t[k - 1][i] & 0xff];
  return t;
}();

std::uint32_t load_le32(const unsigned char* p) {
  return std::uint32_t(p[0]) | (std::uint32_t(p[1]) << 8) | (std::uint32_t(p[2]) << 16) | (std::uint32_t(p[3]) << 24);
}

std::uint64_t load_le64(const unsigned char* p) {
  return std::uint64_t(load_le32(p)) | (std::uint64_t(load_le32(p + 4)) << 32);
}

// Little-endian byte by byte, so the file format does not depend on the host.
void put_le(std::string& out, std::uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) out += static_cast<char>(v >> (8 * i));
}

void put_varint(std::string& out, std::uint64_t v) {
  for (; v >= 0x80; v >>= 7) out += static_cast<char>(v | 0x80);
  out += static_cast<char>(v);
}

std::size_t varint_size(std::uint64_t v) {
  std::size_t n = 1;
  for (; v >= 0x80; v >>= 7) ++n;
  return n;
}

enum Wire : std::uint32_t { kVarint = 0, kFixed64 = 1, kBytes = 2, kFixed32 = 5 };

void put_key(std::string& out, std::uint32_t field, Wire wire) { put_varint(out, (field << 3) | wire); }

void put_length(std::string& out, std::uint32_t field, std::size_t length) {
  put_key(out, field, kBytes);
  put_varint(out, length);
}

// Event fields; proto3 leaves zero-valued scalars out, as torch's protobuf does.
void put_event_header(std::string& out, double wall_time, std::int64_t step) {
  if (const auto bits = std::bit_cast<std::uint64_t>(wall_time); bits != 0) {
    put_key(out, 1, kFixed64);
    put_le(out, bits, 8);
  }
  if (step != 0) {
    put_key(out, 2, kVarint);
    put_varint(out, static_cast<std::uint64_t>(step));  // int64: negatives take ten bytes
  }
}

// TFRecord: length, masked CRC of the length bytes, data, masked CRC of the data.
void put_record(std::string& out, std::string_view data) {
  const std::size_t start = out.size();
  put_le(out, data.size(), 8);
  put_le(out, mask_crc(crc32c(std::string_view(out).substr(start, 8))), 4);
  out += data;
  put_le(out, mask_crc(crc32c(data)), 4);
}

TensorBoardError io_error(const fs::path& path, std::string_view what, int err) {
  return TensorBoardError(fmt::format("{}: {}: {}", path.string(), what, std::strerror(err)));
}

// A cursor over one protobuf message inside the file; `base` is the message's file offset so
// errors can point at the offending byte.
class ProtoReader {
 public:
  ProtoReader(const fs::path& file, std::string_view data, std::size_t base) : file_(file), data_(data), base_(base) {}

  bool done() const { return pos_ == data_.size(); }

  // Returns {field number, wire type}.
  std::pair<std::uint64_t, std::uint32_t> key() {
    key_at_ = pos_;
    const std::uint64_t k = varint();
    if ((k >> 3) == 0) fail(key_at_, "field number 0");
    return {k >> 3, static_cast<std::uint32_t>(k & 7)};
  }

  std::uint64_t varint() {
    const std::size_t at = pos_;
    std::uint64_t v = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      const auto b = static_cast<unsigned char>(take(at, 1)[0]);
      v |= std::uint64_t(b & 0x7f) << shift;
      if (!(b & 0x80)) return v;
    }
    fail(at, "varint longer than 10 bytes");
  }

  std::uint64_t fixed64() { return load_le64(bytes_of(take(pos_, 8))); }
  std::uint32_t fixed32() { return load_le32(bytes_of(take(pos_, 4))); }

  // A length-delimited field's payload as a reader of its own.
  ProtoReader nested() {
    const std::size_t at = pos_;
    const std::uint64_t length = varint();
    if (length > data_.size() - pos_) fail(at, fmt::format("length {} runs past the end of the message", length));
    const std::size_t start = pos_;
    pos_ += length;
    return ProtoReader(file_, data_.substr(start, length), base_ + start);
  }

  void skip(std::uint32_t wire) {
    switch (wire) {
      case kVarint: varint(); break;
      case kFixed64: take(pos_, 8); break;
      case kBytes: nested(); break;
      case kFixed32: take(pos_, 4); break;
      default: fail(key_at_, fmt::format("unsupported wire type {}", wire));  // groups are long deprecated
    }
  }

  std::string_view rest() const { return data_.substr(pos_); }

 private:
  static const unsigned char* bytes_of(std::string_view s) { return reinterpret_cast<const unsigned char*>(s.data()); }

  std::string_view take(std::size_t at, std::size_t n) {
    if (data_.size() - pos_ < n) fail(at, "unexpected end of message");
    const auto out = data_.substr(pos_, n);
    pos_ += n;
    return out;
  }

  [[noreturn]] void fail(std::size_t at, std::string_view what) const {
    throw TensorBoardError(fmt::format("{}: malformed event at byte offset {}: {}", file_.string(), base_ + at, what));
  }

  const fs::path& file_;
  std::string_view data_;
  std::size_t base_;
  std::size_t pos_ = 0;
  std::size_t key_at_ = 0;  // where the last key started, for errors about its field
};

// Summary { repeated Value value = 1; }  Value { string tag = 1; float simple_value = 2; ... }
void read_summary(ProtoReader summary, double wall_time, std::int64_t step, std::vector<Scalar>& out) {
  while (!summary.done()) {
    const auto [field, wire] = summary.key();
    if (field != 1 || wire != kBytes) {
      summary.skip(wire);
      continue;
    }
    ProtoReader value = summary.nested();
    Scalar scalar{.tag = {}, .step = step, .value = 0, .wall_time = wall_time};
    bool simple = false;  // images, histograms, tensors: not ours
    while (!value.done()) {
      const auto [vfield, vwire] = value.key();
      if (vfield == 1 && vwire == kBytes) {
        ProtoReader tag = value.nested();
        scalar.tag = tag.rest();
      } else if (vfield == 2 && vwire == kFixed32) {
        scalar.value = std::bit_cast<float>(value.fixed32());
        simple = true;
      } else {
        value.skip(vwire);
      }
    }
    if (simple) out.push_back(std::move(scalar));
  }
}

// Event { double wall_time = 1; int64 step = 2; string file_version = 3; Summary summary = 5; ... }
void read_event(ProtoReader event, std::vector<Scalar>& out) {
  double wall_time = 0;
  std::int64_t step = 0;
  std::vector<ProtoReader> summaries;  // step and wall_time may follow the summary on the wire
  while (!event.done()) {
    const auto [field, wire] = event.key();
    if (field == 1 && wire == kFixed64) wall_time = std::bit_cast<double>(event.fixed64());
    else if (field == 2 && wire == kVarint) step = static_cast<std::int64_t>(event.varint());
    else if (field == 5 && wire == kBytes) summaries.push_back(event.nested());
    else event.skip(wire);
  }
  for (auto& summary : summaries) read_summary(summary, wall_time, step, out);
}

constexpr std::size_t kBufferBytes = 1 << 16;

}  // namespace

std::uint32_t crc32c(std::string_view data, std::uint32_t crc) {
  const auto& t = kCrcTables;
  auto p = reinterpret_cast<const unsigned char*>(data.data());
  std::size_t n = data.size();
  crc = ~crc;
  for (; n >= 8; p += 8, n -= 8) {
    const std::uint32_t lo = load_le32(p) ^ crc, hi = load_le32(p + 4);
    crc = t[7][lo & 0xff] ^ t[6][(lo >> 8) & 0xff] ^ t[5][(lo >> 16) & 0xff] ^ t[4][lo >> 24] ^ t[3][hi & 0xff] ^
          t[2][(hi >> 8) & 0xff] ^ t[1][(hi >> 16) & 0xff] ^ t[0][hi >> 24];
  }
  for (; n > 0; ++p, --n) crc = (crc >> 8) ^ t[0][(crc ^ *p) & 0xff];
  return ~crc;
}

double wall_time_now() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

std::string event_file_name(std::int64_t unix_seconds, std::string_view hostname) {
  return fmt::format("events.out.tfevents.{}.{}", unix_seconds, hostname);
}

std::string event_file_name() {
  std::array<char, 256> host{};
  if (::gethostname(host.data(), host.size() - 1) != 0) std::strcpy(host.data(), "localhost");
  const auto now = std::chrono::system_clock::now().time_since_epoch();
  return event_file_name(std::chrono::duration_cast<std::chrono::seconds>(now).count(), host.data());
}

EventWriter::EventWriter(const fs::path& file, double start_time)
    : path_(file), fd_(::open(file.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644)) {
  if (fd_ < 0) throw io_error(path_, "cannot create", errno);
  put_event_header(event_, start_time, 0);
  constexpr std::string_view version = "brain.Event:2";
  put_length(event_, 3, version.size());
  event_ += version;
  put_record(buffer_, event_);
  try {
    flush();
  } catch (...) {
    ::close(fd_);
    throw;
  }
}

EventWriter::EventWriter(const fs::path& file, int fd, std::int64_t flushed)
    : path_(file), fd_(fd), flushed_(flushed) {}

EventWriter EventWriter::resume(const fs::path& file, std::int64_t size) {
  cut_back(file, size);
  const int fd = ::open(file.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC);
  if (fd < 0) throw io_error(file, "cannot open", errno);
  return EventWriter(file, fd, size);
}

EventWriter EventWriter::in_directory(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw TensorBoardError(fmt::format("{}: cannot create directory: {}", dir.string(), ec.message()));
  return EventWriter(dir / event_file_name());
}

EventWriter::~EventWriter() { release(); }

EventWriter::EventWriter(EventWriter&& other) noexcept
    : path_(std::move(other.path_)),
      fd_(std::exchange(other.fd_, -1)),
      buffer_(std::move(other.buffer_)),
      event_(std::move(other.event_)),
      flushed_(other.flushed_) {}

EventWriter& EventWriter::operator=(EventWriter&& other) noexcept {
  if (this != &other) {
    release();
    path_ = std::move(other.path_);
    fd_ = std::exchange(other.fd_, -1);
    buffer_ = std::move(other.buffer_);
    event_ = std::move(other.event_);
    flushed_ = other.flushed_;
  }
  return *this;
}

void EventWriter::release() noexcept {
  if (fd_ < 0) return;
  try {
    flush();
  } catch (...) {  // a destructor cannot report it; close() can
  }
  ::close(std::exchange(fd_, -1));
}

void EventWriter::require_open() const {
  if (fd_ < 0) throw TensorBoardError(fmt::format("{}: event writer is closed", path_.string()));
}

void EventWriter::scalar(std::string_view tag, std::int64_t step, float value, double wall_time) {
  require_open();
  if (!is_utf8(tag)) throw std::invalid_argument(fmt::format("{}: scalar tag is not valid UTF-8", path_.string()));
  // Sizes are known up front, so the nested messages are written in place without temporaries.
  const std::size_t value_size = 1 + varint_size(tag.size()) + tag.size() + 1 + 4;
  const std::size_t summary_size = 1 + varint_size(value_size) + value_size;
  event_.clear();
  put_event_header(event_, wall_time, step);
  put_length(event_, 5, summary_size);  // Event.summary
  put_length(event_, 1, value_size);    // Summary.value
  put_length(event_, 1, tag.size());    // Value.tag
  event_ += tag;
  put_key(event_, 2, kFixed32);  // Value.simple_value
  put_le(event_, std::bit_cast<std::uint32_t>(value), 4);
  put_record(buffer_, event_);
  if (buffer_.size() >= kBufferBytes) flush();
}

void EventWriter::flush() {
  require_open();
  const std::size_t done = write_fully(fd_, buffer_);
  flushed_ += static_cast<std::int64_t>(done);
  if (done < buffer_.size()) {
    const int err = errno;
    buffer_.erase(0, done);  // what did reach the file must not be written twice on a retry
    throw io_error(path_, "cannot write", err);
  }
  buffer_.clear();
}

void EventWriter::close() {
  flush();
  if (::close(std::exchange(fd_, -1)) != 0) throw io_error(path_, "cannot write", errno);
}

std::vector<Scalar> read_scalars(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw io_error(file, "cannot read", errno);
  const std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  if (in.bad()) throw io_error(file, "cannot read", errno);

  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
  const auto corrupt = [&](std::size_t offset, std::string_view what) {
    return TensorBoardError(fmt::format("{}: {} in record at byte offset {}", file.string(), what, offset));
  };
  std::vector<Scalar> out;
  for (std::size_t offset = 0; offset < bytes.size();) {
    const std::size_t left = bytes.size() - offset;
    if (left < 12) throw corrupt(offset, fmt::format("truncated header ({} of 12 bytes)", left));
    const std::string_view header(bytes.data() + offset, 8);
    if (mask_crc(crc32c(header)) != load_le32(p + offset + 8)) throw corrupt(offset, "bad length CRC");
    const std::uint64_t length = load_le64(p + offset);
    if (length > left - 12 || left - 12 - length < 4)
      throw corrupt(offset, fmt::format("truncated data ({} bytes declared, {} present)", length, left - 12));
    const std::size_t data_offset = offset + 12;
    const std::string_view data(bytes.data() + data_offset, length);
    if (mask_crc(crc32c(data)) != load_le32(p + data_offset + length)) throw corrupt(offset, "bad data CRC");
    read_event(ProtoReader(file, data, data_offset), out);
    offset = data_offset + length + 4;
  }
  return out;
}

}  // namespace rle::engine
