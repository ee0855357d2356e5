// Writing a run: record files flushed as they grow, whole files replaced atomically, JSON.
#pragma once

#include <cstdio>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace rle::engine {

// Writes `content` to a temporary file beside `path`, syncs it and renames it over `path`, so a
// reader sees the old file or the new one, never a torn one. Throws BadInput if it cannot be created,
// RunFailure if it cannot be written (errors.hpp), naming the file.
void write_file_atomic(const std::filesystem::path& path, std::string_view content);

// The whole of a file; BadInput if it cannot be read.
std::string read_file(const std::filesystem::path& path);

// Cuts `path` back to its first `size` bytes (what a checkpoint recorded of it), for a resumed
// run to append to; BadInput if the file is missing or shorter.
void cut_back(const std::filesystem::path& path, std::int64_t size);

// An append-only CSV record file with a header row.
class CsvFile {
 public:
  // A new file with its header.
  CsvFile(const std::filesystem::path& path, std::string_view header);
  // An existing file, cut back to its first `size` bytes (a checkpoint's view of it) and appended to.
  CsvFile(const std::filesystem::path& path, std::int64_t size);
  ~CsvFile();
  CsvFile(const CsvFile&) = delete;
  CsvFile& operator=(const CsvFile&) = delete;
  void row(std::string_view line);  // without the newline
  void flush();                     // to the OS, with an error if the disk refused it
  std::int64_t size() const { return size_; }  // bytes written so far, header included

 private:
  std::filesystem::path path_;
  std::FILE* file_;
  std::int64_t size_ = 0;
};

// A small streaming JSON writer: objects, arrays, and scalars with commas placed for you.
class JsonWriter {
 public:
  JsonWriter& begin_object(std::string_view key = {}) { return open(key, '{'); }
  JsonWriter& end_object() { return close('}'); }
  JsonWriter& begin_array(std::string_view key = {}) { return open(key, '['); }
  JsonWriter& end_array() { return close(']'); }
  JsonWriter& field(std::string_view key, std::string_view value);
  JsonWriter& field(std::string_view key, const char* value) { return field(key, std::string_view(value)); }
  JsonWriter& field(std::string_view key, const std::string& value) { return field(key, std::string_view(value)); }
  JsonWriter& field(std::string_view key, double value);
  JsonWriter& field(std::string_view key, std::int64_t value);
  JsonWriter& field(std::string_view key, bool value);
  JsonWriter& element(double value);
  const std::string& str() const { return out_; }

 private:
  void prefix(std::string_view key);
  JsonWriter& open(std::string_view key, char bracket);
  JsonWriter& close(char bracket);
  std::string out_;
  std::vector<bool> first_;  // per open container: nothing written yet
};

}  // namespace rle::engine
