// Reading the reference CSV files: a header row, comma-separated, nothing quoted.
#pragma once

#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace rle::test {

class Csv {
 public:
  explicit Csv(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw std::runtime_error("cannot open " + path);
    std::string line;
    std::getline(in, line);
    header_ = split(line);
    for (std::size_t i = 0; i < header_.size(); ++i) column_[header_[i]] = i;
    while (std::getline(in, line))
      if (!line.empty()) rows_.push_back(split(line));
  }

  std::size_t size() const { return rows_.size(); }
  bool has(const std::string& name) const { return column_.count(name) > 0; }
  const std::string& at(std::size_t row, const std::string& name) const { return rows_.at(row).at(column_.at(name)); }
  double number(std::size_t row, const std::string& name) const { return std::stod(at(row, name)); }
  long long integer(std::size_t row, const std::string& name) const { return std::stoll(at(row, name)); }
  unsigned long long unsigned_integer(std::size_t row, const std::string& name) const {
    return std::stoull(at(row, name));
  }

 private:
  static std::vector<std::string> split(const std::string& line) {
    std::vector<std::string> out;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) out.push_back(cell);
    return out;
  }
  std::vector<std::string> header_;
  std::map<std::string, std::size_t> column_;
  std::vector<std::vector<std::string>> rows_;
};

}  // namespace rle::test
