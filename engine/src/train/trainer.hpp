// The DQN trainer: the paper's Algorithm 2 (double DQN with a target network), SB3's
// hyperparameters, exact checkpoints. LibTorch stays behind this header.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>

#include "setup/config.hpp"

namespace rle::engine {

class Trainer {
 public:
  // Builds every component of `plan`, so a bad config fails here, before anything is written.
  Trainer(Plan plan, int threads);
  ~Trainer();
  std::int64_t max_episode_steps() const;
  // Trains and writes the run into `run_dir`: a fresh, empty directory, or with `resume` one
  // holding this plan's checkpoint, which is continued exactly. A stop request (runtime/stop.hpp)
  // writes a checkpoint at the end of the current step and throws Interrupted.
  void run(const std::filesystem::path& run_dir, bool resume);

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rle::engine
