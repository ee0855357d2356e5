#include "io/csv.hpp"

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

}  // namespace rle::engine
