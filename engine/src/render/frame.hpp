// Frames of an environment: its render() drawn with Cairo into an RGB image of any size, and PNG.
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

#include "rle/environment.hpp"

namespace rle::engine {

// An RGB image: rows top to bottom, 3 bytes (r, g, b) per pixel.
struct Frame {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;

  Rgb at(int x, int y) const {
    const std::uint8_t* p = &rgb[3 * (static_cast<std::size_t>(y) * width + x)];
    return {p[0], p[1], p[2]};
  }
  friend bool operator==(const Frame&, const Frame&) = default;
};

// Whether the environment declares a frame (EnvSpec::frame_width/height), i.e. renders.
bool renders(const EnvSpec& spec);

// The environment's current state drawn into a width x height frame: its native frame scaled
// (each axis on its own, so another aspect ratio stretches the picture), antialiased by Cairo.
// Throws rle::EnvironmentError naming an environment that does not render; std::invalid_argument
// for a size below 1 x 1 or above 16384 x 16384.
Frame render_frame(const Environment& env, int width, int height);
// At the native size.
Frame render_frame(const Environment& env);

// Writes a frame as a PNG file, through a temporary file renamed over `path` (rle::Error naming
// the file if it cannot be written).
void write_png(const Frame& frame, const std::filesystem::path& path);

}  // namespace rle::engine
