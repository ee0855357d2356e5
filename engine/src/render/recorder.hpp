// `engine eval --frames DIR --video FILE.gif`: the frames of greedy episodes as PNG files and as
// one animated GIF.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include "render/gif.hpp"
#include "train/evaluate.hpp"

namespace rle::engine {

struct RecordOptions {
  std::optional<std::filesystem::path> frames_dir;  // DIR/episode_EEE_step_TTTT.png
  std::optional<std::filesystem::path> video;       // every episode, one after the other, in one GIF
  std::int64_t every = 1;                           // every K-th step (0 included) of each episode
  int fps = 30;

  bool any() const { return frames_dir || video; }
};

// Step 0 is the state after the reset; step t the state after t steps.
class FrameRecorder final : public EvalObserver {
 public:
  explicit FrameRecorder(RecordOptions options);
  // BadInput naming an environment plugin that does not render.
  void begin(const Environment& env, const std::string& env_plugin) override;
  void observe(const Environment& env, std::int64_t episode, std::int64_t step) override;
  void end() override;  // writes the GIF

  std::int64_t frames_written() const { return pngs_; }

 private:
  RecordOptions options_;
  std::unique_ptr<GifWriter> gif_;
  std::int64_t pngs_ = 0;
  std::string env_plugin_;  // named when its render() fails
};

}  // namespace rle::engine
