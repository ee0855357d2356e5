// The DQN trainer: the paper's Algorithm 2 (double DQN with a target network), SB3's
// hyperparameters. LibTorch stays behind this header.
#pragma once

#include <filesystem>
#include <memory>

#include "config.hpp"

namespace rle::engine {

// One intra-op thread per run by default: runs go in parallel processes instead.
void configure_torch(int threads);

class Trainer {
 public:
  // Builds every component of `plan`, so a bad config fails here, before anything is written.
  Trainer(Plan plan, int threads);
  ~Trainer();
  std::int64_t max_episode_steps() const;
  // Trains and writes the run into `run_dir`, an existing empty directory.
  void run(const std::filesystem::path& run_dir);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rle::engine
