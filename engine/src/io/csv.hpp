// The record files of a run (episodes.csv, updates.csv): appended to row by row, flushed as they grow.
#pragma once

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string_view>

namespace rle::engine {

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
  void row(std::string_view line);             // without the newline
  void flush();                                // to the OS, with an error if the disk refused it
  std::int64_t size() const { return size_; }  // bytes written so far, header included

 private:
  std::filesystem::path path_;
  std::FILE* file_;
  std::int64_t size_ = 0;
};

}  // namespace rle::engine
