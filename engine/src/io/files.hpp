// Files the engine writes whole, reads whole, or appends to after a checkpoint.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

#include "errors.hpp"

namespace rle::engine {

// A file that cannot be opened (created, read) is bad input: "PATH: WHAT: <errno's reason>". One
// that cannot be written once open, e.g. on a full disk, is a run-time failure: the last good
// checkpoint is whole and the run resumes once there is room.
BadInput cannot_open(const std::filesystem::path& path, const std::string& what);
RunFailure cannot_write(const std::filesystem::path& path);

// Writes `content` to a temporary file beside `path`, syncs it and renames it over `path`, so a
// reader sees the old file or the new one, never a torn one.
void write_file_atomic(const std::filesystem::path& path, std::string_view content);

// Writes all of `data` to the file descriptor, going on after an interrupted or partial write().
// Returns how many bytes reached the file: all of them, or fewer, with errno saying why not.
std::size_t write_fully(int fd, std::string_view data);

// The whole of a file; BadInput if it cannot be read.
std::string read_file(const std::filesystem::path& path);

// The running engine's directory (its bin/; empty if /proc cannot say), and share/rle beside it
// (in the build tree as when installed): tools/plot and the paper's data that commands read.
std::filesystem::path engine_directory();
std::filesystem::path share_directory();

// Cuts `path` back to its first `size` bytes (what a checkpoint recorded of it), for a resumed
// run to append to; BadInput if the file is missing or shorter.
void cut_back(const std::filesystem::path& path, std::int64_t size);

}  // namespace rle::engine
