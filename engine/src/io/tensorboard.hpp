// TensorBoard event files with scalar summaries, byte-compatible with what
// torch.utils.tensorboard.SummaryWriter writes: TFRecord framing around hand-encoded Event protos.
#pragma once

#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "errors.hpp"

namespace rle::engine {

// An event file could not be written or read; the message names the file (and, when reading a
// damaged file, the byte offset). A run-time failure (exit 1) even when the file cannot be
// created: the engine writes it into the run directory it has just made.
class TensorBoardError : public RunFailure {
 public:
  using RunFailure::RunFailure;
};

// CRC-32C (Castagnoli). Pass a previous result as `crc` to continue it over more data.
std::uint32_t crc32c(std::string_view data, std::uint32_t crc = 0);

// TFRecord's masked form of a CRC, stored in the file.
constexpr std::uint32_t mask_crc(std::uint32_t crc) { return ((crc >> 15) | (crc << 17)) + 0xa282ead8u; }

// Seconds since the Unix epoch, as TensorBoard's wall_time.
double wall_time_now();

// "events.out.tfevents.<unix_seconds>.<hostname>"; the second form uses now and this host.
std::string event_file_name(std::int64_t unix_seconds, std::string_view hostname);
std::string event_file_name();

// Appends scalar events to one event file. Buffered: records reach the file when the buffer
// fills, on flush(), close() or destruction. Not thread-safe.
class EventWriter {
 public:
  // Creates (or truncates) `file` and writes the file_version event, stamped `start_time`, to it
  // at once so TensorBoard sees the run.
  explicit EventWriter(const std::filesystem::path& file, double start_time = wall_time_now());
  // Creates `dir` if needed and writes `dir / event_file_name()`.
  static EventWriter in_directory(const std::filesystem::path& dir);
  // Continues `file` from its first `size` bytes (a resumed run's checkpoint): what came after is
  // cut off (cut_back, io/files.hpp), so the file holds the events of an uninterrupted run.
  static EventWriter resume(const std::filesystem::path& file, std::int64_t size);
  ~EventWriter();  // flushes, ignoring errors: call close() to see them
  EventWriter(EventWriter&& other) noexcept;
  EventWriter& operator=(EventWriter&& other) noexcept;

  // `tag` must be UTF-8 (std::invalid_argument otherwise): protobuf readers reject anything else.
  void scalar(std::string_view tag, std::int64_t step, float value, double wall_time);
  void scalar(std::string_view tag, std::int64_t step, float value) { scalar(tag, step, value, wall_time_now()); }
  // Hands everything buffered to the OS, where TensorBoard (another process) can read it.
  void flush();
  // Flushes and closes; the writer is unusable afterwards.
  void close();
  const std::filesystem::path& path() const { return path_; }
  // Bytes in the file: everything flushed so far.
  std::int64_t flushed_size() const { return flushed_; }

 private:
  EventWriter(const std::filesystem::path& file, int fd, std::int64_t flushed);
  void require_open() const;
  void release() noexcept;

  std::filesystem::path path_;
  int fd_ = -1;
  std::string buffer_;  // whole framed records not yet written
  std::string event_;   // scratch for one encoded Event, reused to avoid allocations
  std::int64_t flushed_ = 0;
};

struct Scalar {
  std::string tag;
  std::int64_t step = 0;
  float value = 0;
  double wall_time = 0;
};

// Every simple_value scalar in an event file, in file order. Verifies both CRCs of every record;
// skips events without scalars (file_version, ...) and unknown fields. Throws TensorBoardError
// naming the file and byte offset on a bad CRC, a truncated record or a malformed proto.
std::vector<Scalar> read_scalars(const std::filesystem::path& file);

}  // namespace rle::engine
