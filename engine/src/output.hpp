// Writing a run: record files flushed as they grow, whole files replaced atomically, JSON.
#pragma once

#include <cstdio>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace rle::engine {

// Writes `content` to a temporary file beside `path`, syncs it and renames it over `path`, so a
// reader sees the old file or the new one, never a torn one. Throws rle::Error naming the file.
void write_file_atomic(const std::filesystem::path& path, std::string_view content);

// The SHA-256 of a file's bytes, as 64 hex digits.
std::string sha256_file(const std::filesystem::path& path);

// An append-only CSV record file with a header row.
class CsvFile {
 public:
  CsvFile(const std::filesystem::path& path, std::string_view header);
  ~CsvFile();
  CsvFile(const CsvFile&) = delete;
  CsvFile& operator=(const CsvFile&) = delete;
  void row(std::string_view line);  // without the newline
  void flush();                     // to the OS, with an error if the disk refused it

 private:
  std::filesystem::path path_;
  std::FILE* file_;
};

// A small streaming JSON writer: objects, arrays, and scalars with commas placed for you.
class JsonWriter {
 public:
  JsonWriter& begin_object(std::string_view key = {});
  JsonWriter& end_object();
  JsonWriter& begin_array(std::string_view key = {});
  JsonWriter& end_array();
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
  std::string out_;
  std::vector<bool> first_;  // per open container: nothing written yet
};

}  // namespace rle::engine
