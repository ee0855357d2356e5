// CSV files: the record files a run appends to (episodes.csv, updates.csv, evals.csv) and the one
// reader of every CSV file the engine, its tools and its tests read. io/table.hpp puts typed rows
// on both; io/run_files.hpp names the engine's files.
#pragma once

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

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

// A whole CSV file read back: a header row, then rows of exactly as many comma-separated cells
// (nothing quoted; CRLF line ends and blank lines tolerated), each ended by its line end. Whatever
// is wrong (a missing file or column, a short row, a last line cut short, a cell that is not a
// number) is BadInput naming the file, and its line and column where there is one.
class CsvTable {
 public:
  explicit CsvTable(const std::filesystem::path& path);
  static CsvTable parse(std::string_view text, const std::string& source);

  std::size_t size() const { return rows_.size(); }
  std::size_t width() const { return header_.size(); }
  const std::vector<std::string>& header() const { return header_; }
  bool has(std::string_view name) const;
  std::size_t column(std::string_view name) const;  // its index; BadInput if there is none

  const std::string& at(std::size_t row, std::size_t column) const { return rows_.at(row).at(column); }
  double number(std::size_t row, std::size_t column) const;
  float single(std::size_t row, std::size_t column) const;  // a float32 value, read as float
  std::int64_t integer(std::size_t row, std::size_t column) const;
  std::uint64_t unsigned_integer(std::size_t row, std::size_t column) const;  // a seed up to 2^64 - 1
  bool flag(std::size_t row, std::size_t column) const;                       // 0 or 1
  // The same by column name.
  const std::string& at(std::size_t row, std::string_view name) const { return at(row, column(name)); }
  double number(std::size_t row, std::string_view name) const { return number(row, column(name)); }
  float single(std::size_t row, std::string_view name) const { return single(row, column(name)); }
  std::int64_t integer(std::size_t row, std::string_view name) const { return integer(row, column(name)); }
  std::uint64_t unsigned_integer(std::size_t row, std::string_view name) const {
    return unsigned_integer(row, column(name));
  }
  bool flag(std::size_t row, std::string_view name) const { return flag(row, column(name)); }

 private:
  CsvTable() = default;
  [[noreturn]] void bad_cell(std::size_t row, std::size_t column, const char* expected) const;
  std::string source_;
  std::vector<std::string> header_;
  std::vector<std::vector<std::string>> rows_;
  std::vector<std::size_t> lines_;  // each row's line in the file, from 1
};

}  // namespace rle::engine
