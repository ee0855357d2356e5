#include "io/utf8.hpp"

#include <cstdint>

namespace rle::engine {

bool is_utf8(std::string_view s) {
  for (std::size_t i = 0; i < s.size();) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c < 0x80) {
      ++i;
      continue;
    }
    // The lead byte's length, its payload bits and the least code point that needs that length.
    struct Lead {
      std::size_t len;
      std::uint32_t cp, min;
    };
    Lead lead{};
    if ((c & 0xE0) == 0xC0) lead = {.len = 2, .cp = c & 0x1Fu, .min = 0x80};
    else if ((c & 0xF0) == 0xE0) lead = {.len = 3, .cp = c & 0x0Fu, .min = 0x800};
    else if ((c & 0xF8) == 0xF0) lead = {.len = 4, .cp = c & 0x07u, .min = 0x10000};
    else return false;
    auto [len, cp, min] = lead;
    if (s.size() - i < len) return false;
    for (std::size_t k = 1; k < len; ++k) {
      const auto cc = static_cast<unsigned char>(s[i + k]);
      if ((cc & 0xC0) != 0x80) return false;
      cp = (cp << 6) | (cc & 0x3F);
    }
    if (cp < min || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return false;
    i += len;
  }
  return true;
}

}  // namespace rle::engine
