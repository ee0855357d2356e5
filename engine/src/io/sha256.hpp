// SHA-256 digests (OpenSSL's libcrypto), as 64 lowercase hex digits: checkpoints end with the one
// of their contents; summaries and sweep manifests record every plugin file's.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>

namespace rle::engine {

std::string sha256_hex(std::string_view bytes);
// Of a file's bytes; BadInput if it cannot be read.
std::string sha256_file(const std::filesystem::path& path);

}  // namespace rle::engine
