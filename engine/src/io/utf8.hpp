// UTF-8 validation: TOML files must be UTF-8 (so must what --set adds to a config), and protobuf
// readers refuse a TensorBoard tag that is not.
#pragma once

#include <string_view>

namespace rle::engine {

// Whether `s` is well-formed UTF-8: no overlong forms, surrogates or code points past U+10FFFF.
bool is_utf8(std::string_view s);

}  // namespace rle::engine
