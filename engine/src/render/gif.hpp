// Animated GIFs of frames, with giflib.
#pragma once

#include <filesystem>
#include <memory>

#include "render/frame.hpp"

namespace rle::engine {

// Frames of one size, played at `fps` in a loop. Each frame has its own colour table: its colours
// when it has at most 256, else its 256 most frequent ones, every rarer colour becoming the
// nearest of those. The environments' frames are a few flat colours and the blends of their
// antialiased edges (CartPole 30 to 200 colours, LunarLander 350 to 500): the flat colours and
// all but the rarest blends stay exact, which a fixed palette or a median cut would not keep.
// After the first frame, each frame stores only the rectangle in which it differs from the one
// before (an episode's frames change where the agent moves). A GIF counts time in hundredths of a
// second: frame k starts at round(100 k / fps), and browsers slow down delays below 2/100 s, so
// fps is 1 to 50.
// The file is encoded in memory and written by finish() through a temporary file and a rename; a
// writer destroyed before finish() writes nothing.
class GifWriter {
 public:
  static constexpr int max_fps = 50;
  // std::invalid_argument for a size below 1 x 1 or above 65535 a side, or an fps out of range.
  GifWriter(std::filesystem::path path, int width, int height, int fps);
  ~GifWriter();
  GifWriter(const GifWriter&) = delete;
  GifWriter& operator=(const GifWriter&) = delete;

  void add(const Frame& frame);  // std::invalid_argument for a frame of another size
  void finish();                 // rle::Error naming the file if it cannot be written
  int frames() const { return frames_; }

 private:
  struct Encoder;
  std::filesystem::path path_;
  int width_, height_, fps_, frames_ = 0;
  std::unique_ptr<Encoder> encoder_;
};

}  // namespace rle::engine
