// The DQN trainer: the paper's Algorithm 2 (double DQN with a target network), SB3's
// hyperparameters, exact checkpoints. LibTorch stays behind this header.
#pragma once

#include <filesystem>
#include <memory>

#include "setup/config.hpp"
#include "errors.hpp"

namespace rle::engine {

// One intra-op thread per run by default: runs go in parallel processes instead.
void configure_torch(int threads);

// Asks a running Trainer to checkpoint and stop at the end of the current step (async-signal-safe).
void request_stop(int signal) noexcept;
// The signal of a pending stop request, or 0.
int stop_requested() noexcept;

class Trainer {
 public:
  // Builds every component of `plan`, so a bad config fails here, before anything is written.
  Trainer(Plan plan, int threads);
  ~Trainer();
  std::int64_t max_episode_steps() const;
  // Trains and writes the run into `run_dir`: a fresh, empty directory, or with `resume` one
  // holding this plan's checkpoint, which is continued exactly.
  void run(const std::filesystem::path& run_dir, bool resume);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rle::engine
