// A little-endian byte stream for checkpoints: plugins save and restore their state with it.
// A reader that runs past the end, or a vector larger than what is left, throws rle::Error, so
// a truncated or foreign checkpoint is refused instead of read as garbage.
#pragma once

#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "rle/error.hpp"

namespace rle {

class ByteWriter {
 public:
  template <class T>
  void put(const T& value) {
    static_assert(std::is_trivially_copyable_v<T>);
    bytes_.append(reinterpret_cast<const char*>(&value), sizeof(T));
  }
  template <class T>
  void put_vector(const std::vector<T>& values) {
    static_assert(std::is_trivially_copyable_v<T>);
    put<std::uint64_t>(values.size());
    if (!values.empty()) bytes_.append(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(T));
  }
  void put_bools(const std::vector<bool>& values) {
    put<std::uint64_t>(values.size());
    for (bool b : values) put<std::uint8_t>(b);
  }
  void put_string(std::string_view s) {
    put<std::uint64_t>(s.size());
    bytes_.append(s);
  }
  const std::string& bytes() const { return bytes_; }
  std::string take() { return std::move(bytes_); }

 private:
  std::string bytes_;
};

class ByteReader {
 public:
  ByteReader(std::string_view bytes, std::string what) : bytes_(bytes), what_(std::move(what)) {}

  template <class T>
  T get() {
    static_assert(std::is_trivially_copyable_v<T>);
    T value;
    std::memcpy(&value, take(sizeof(T)), sizeof(T));
    return value;
  }
  template <class T>
  std::vector<T> get_vector() {
    const auto n = get<std::uint64_t>();
    if (n > (bytes_.size() - pos_) / sizeof(T)) fail();
    std::vector<T> values(n);
    const char* from = take(n * sizeof(T));
    if (n) std::memcpy(values.data(), from, n * sizeof(T));  // an empty vector's data() may be null
    return values;
  }
  std::vector<bool> get_bools() {
    const auto n = get<std::uint64_t>();
    if (n > bytes_.size() - pos_) fail();
    std::vector<bool> values(n);
    for (std::uint64_t i = 0; i < n; ++i) values[i] = get<std::uint8_t>() != 0;
    return values;
  }
  std::string get_string() {
    const auto n = get<std::uint64_t>();
    if (n > bytes_.size() - pos_) fail();
    return std::string(take(n), n);
  }
  bool done() const { return pos_ == bytes_.size(); }
  // Throws unless every byte was read: trailing bytes mean a different layout.
  void finish() const {
    if (!done()) throw Error(what_ + ": unexpected trailing bytes (written by another version?)");
  }

 private:
  [[noreturn]] void fail() const { throw Error(what_ + ": truncated or corrupt state"); }
  const char* take(std::size_t n) {
    if (n > bytes_.size() - pos_) fail();
    const char* p = bytes_.data() + pos_;
    pos_ += n;
    return p;
  }
  std::string_view bytes_;
  std::string what_;
  std::size_t pos_ = 0;
};

}  // namespace rle
