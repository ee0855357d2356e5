// Typed CSV tables: a row type lists its columns once (name and member), and that list is the
// file's header, how each row is written and how it is read back. io/run_files.hpp defines the
// engine's tables with it; io/csv.hpp reads and writes the text.
//
//   struct Row {
//     std::int64_t step;  double loss;
//     static constexpr auto columns() { return std::tuple{column("step", &Row::step), column("loss", &Row::loss)}; }
//   };
//
// Cells are written as the engine always wrote them: integers in decimal, floating-point numbers
// in their shortest round-trip form (a float as a float, a double as a double), flags as 0 or 1.
// A column may be named by the file that holds it (an empty name: updates.csv's explorer value,
// "epsilon" or "temperature"); such a column is found by its position.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <tuple>
#include <vector>

#include <fmt/format.h>

#include "errors.hpp"
#include "io/csv.hpp"

namespace rle::engine {

template <class Row, class T>
struct Column {
  std::string_view name;  // empty: named by the file (see above)
  T Row::*member;
};
template <class Row, class T>
constexpr Column<Row, T> column(std::string_view name, T Row::*member) {
  return {name, member};
}

namespace table_detail {

template <class T>
std::string cell(const T& value) {
  if constexpr (std::is_same_v<T, bool>) return value ? "1" : "0";
  else return fmt::format("{}", value);
}

template <class T>
T parse(const CsvTable& csv, std::size_t row, std::size_t column) {
  if constexpr (std::is_same_v<T, bool>) return csv.flag(row, column);
  else if constexpr (std::is_same_v<T, std::int64_t>) return csv.integer(row, column);
  else if constexpr (std::is_same_v<T, float>) return csv.single(row, column);
  else if constexpr (std::is_same_v<T, double>) return csv.number(row, column);
  else if constexpr (std::is_same_v<T, std::string>) return csv.at(row, column);
  else static_assert(!sizeof(T), "a column is bool, std::int64_t, float, double or std::string");
}

}  // namespace table_detail

// The header line of Row's file, `named` standing for a column the file names.
template <class Row>
std::string csv_header(std::string_view named = {}) {
  std::string out;
  std::apply(
      [&](const auto&... c) {
        ((out += (out.empty() ? "" : ",") + std::string(c.name.empty() ? named : c.name)), ...);
      },
      Row::columns());
  return out;
}

// One row's line, without the newline.
template <class Row>
std::string csv_line(const Row& row) {
  std::string out;
  bool first = true;
  std::apply(
      [&](const auto&... c) {
        ((out += (first ? "" : ","), out += table_detail::cell(row.*(c.member)), first = false), ...);
      },
      Row::columns());
  return out;
}

// A whole file of rows, header first.
template <class Row>
std::string csv_text(const std::vector<Row>& rows, std::string_view named = {}) {
  std::string out = csv_header<Row>(named) + "\n";
  for (const auto& row : rows) out += csv_line(row) + "\n";
  return out;
}

// A record file of Row's rows, appended to as a run goes (io/csv.hpp's CsvFile).
template <class Row>
class RecordFile : public CsvFile {
 public:
  // A new file with its header, `named` naming a column the file names.
  explicit RecordFile(const std::filesystem::path& path, std::string_view named = {})
      : CsvFile(path, csv_header<Row>(named)) {}
  // An existing one, cut back to its first `size` bytes.
  RecordFile(const std::filesystem::path& path, std::int64_t size) : CsvFile(path, size) {}
  void add(const Row& row) { this->row(csv_line(row)); }
};

// The rows of a file of Row's columns (found by name, a file-named one by position; other columns
// are ignored). BadInput naming the file, and the line and column where a value is wrong.
template <class Row>
std::vector<Row> read_rows(const std::filesystem::path& path) {
  const CsvTable csv(path);
  std::vector<std::size_t> at;
  std::size_t position = 0;
  std::apply(
      [&](const auto&... c) { ((at.push_back(c.name.empty() ? position : csv.column(c.name)), ++position), ...); },
      Row::columns());
  if (position > csv.width())
    throw BadInput(path.string() + ": has " + std::to_string(csv.width()) + " columns, expected " +
                   std::to_string(position));
  std::vector<Row> rows(csv.size());
  for (std::size_t r = 0; r < rows.size(); ++r) {
    std::size_t k = 0;
    std::apply(
        [&](const auto&... c) {
          ((rows[r].*(c.member) =
                table_detail::parse<std::remove_reference_t<decltype(rows[r].*(c.member))>>(csv, r, at[k++])),
           ...);
        },
        Row::columns());
  }
  return rows;
}

}  // namespace rle::engine
