#include "io/csv.hpp"

#include <algorithm>
#include <charconv>

#include "errors.hpp"
#include "io/files.hpp"

namespace fs = std::filesystem;

namespace rle::engine {

CsvFile::CsvFile(const fs::path& path, std::string_view header) : path_(path), file_(std::fopen(path.c_str(), "w")) {
  if (!file_) throw cannot_open(path, "cannot create");
  row(header);
}

CsvFile::CsvFile(const fs::path& path, std::int64_t size) : path_(path), file_(nullptr), size_(size) {
  cut_back(path, size);
  file_ = std::fopen(path.c_str(), "a");
  if (!file_) throw cannot_open(path, "cannot open");
}

CsvFile::~CsvFile() {
  if (file_) std::fclose(file_);
}

void CsvFile::row(std::string_view line) {
  if (std::fwrite(line.data(), 1, line.size(), file_) != line.size() || std::fputc('\n', file_) == EOF)
    throw cannot_write(path_);
  size_ += static_cast<std::int64_t>(line.size()) + 1;
}

void CsvFile::flush() {
  if (std::fflush(file_) != 0) throw cannot_write(path_);
}

namespace {

std::vector<std::string> split(std::string_view line) {
  std::vector<std::string> cells;
  for (std::size_t start = 0;;) {
    const auto comma = line.find(',', start);
    cells.emplace_back(line.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start));
    if (comma == std::string_view::npos) return cells;
    start = comma + 1;
  }
}

// The whole of `cell` as a T (from_chars: no leading space or '+', nothing after the number).
template <class T>
bool convert(const std::string& cell, T& value) {
  const char* end = cell.data() + cell.size();
  const auto [ptr, ec] = std::from_chars(cell.data(), end, value);
  return ec == std::errc() && ptr == end && !cell.empty();
}

}  // namespace

CsvTable::CsvTable(const fs::path& path) : CsvTable(parse(read_file(path), path.string())) {}

CsvTable CsvTable::parse(std::string_view text, const std::string& source) {
  CsvTable t;
  t.source_ = source;
  std::size_t line_number = 0;
  for (std::size_t start = 0; start < text.size();) {
    auto end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(start, end - start);
    start = end + 1;
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.empty()) continue;
    auto cells = split(line);
    if (t.header_.empty()) {
      t.header_ = std::move(cells);
      continue;
    }
    if (cells.size() != t.header_.size())
      throw BadInput(source + ":" + std::to_string(line_number) + ": " + std::to_string(cells.size()) +
                     " cells, expected " + std::to_string(t.header_.size()) + " (the header's)");
    t.rows_.push_back(std::move(cells));
    t.lines_.push_back(line_number);
  }
  if (t.header_.empty()) throw BadInput(source + ": empty, expected a header row");
  // Every writer ends a row with its line end: a last line without one is a row cut short.
  if (text.back() != '\n')
    throw BadInput(source + ":" + std::to_string(line_number) +
                   ": the last line has no line end (the file was cut short)");
  return t;
}

bool CsvTable::has(std::string_view name) const {
  return std::find(header_.begin(), header_.end(), name) != header_.end();
}

std::size_t CsvTable::column(std::string_view name) const {
  const auto it = std::find(header_.begin(), header_.end(), name);
  if (it != header_.end()) return static_cast<std::size_t>(it - header_.begin());
  std::string columns;
  for (const auto& h : header_) columns += (columns.empty() ? "" : ",") + h;
  throw BadInput(source_ + ": no column '" + std::string(name) + "' (its header is " + columns + ")");
}

void CsvTable::bad_cell(std::size_t row, std::size_t column, const char* expected) const {
  throw BadInput(source_ + ":" + std::to_string(lines_.at(row)) + ": column '" + header_.at(column) + "': '" +
                 at(row, column) + "' is not " + expected);
}

double CsvTable::number(std::size_t row, std::size_t column) const {
  double v = 0;
  if (!convert(at(row, column), v)) bad_cell(row, column, "a number");
  return v;
}

float CsvTable::single(std::size_t row, std::size_t column) const {
  float v = 0;
  if (!convert(at(row, column), v)) bad_cell(row, column, "a number");
  return v;
}

std::int64_t CsvTable::integer(std::size_t row, std::size_t column) const {
  std::int64_t v = 0;
  if (!convert(at(row, column), v)) bad_cell(row, column, "an integer");
  return v;
}

std::uint64_t CsvTable::unsigned_integer(std::size_t row, std::size_t column) const {
  std::uint64_t v = 0;
  if (!convert(at(row, column), v)) bad_cell(row, column, "a non-negative integer");
  return v;
}

bool CsvTable::flag(std::size_t row, std::size_t column) const {
  const auto& cell = at(row, column);
  if (cell != "0" && cell != "1") bad_cell(row, column, "0 or 1");
  return cell == "1";
}

}  // namespace rle::engine
