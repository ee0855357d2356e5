// How much a network's Q-values depend on the rest of their minibatch: the paper's TQN attends
// over the minibatch, so it learns from Q(s | the batch) and acts with Q(s alone). For a run's
// final model: states visited by its epsilon-greedy policy at the end of training (what its replay
// buffer holds then), each state's Q-values alone (batch 1, how it acts) and inside shuffled
// training-sized minibatches of those states (how it learns), both in eval mode (no dropout).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "io/table.hpp"

namespace rle::engine {

struct BatchDependence {
  std::string env, experiment;
  std::uint64_t seed = 0;
  std::int64_t states = 0, batch_size = 0;
  double mean_abs_difference = 0;  // mean over states and actions of |Q alone - Q in its minibatch|
  double mean_abs_q = 0;           // mean |Q alone|, the scale of the above
  double action_disagreement = 0;  // the fraction of states whose greedy action differs
  // A row of a study's batch_dependence.csv.
  static constexpr auto columns() {
    return std::tuple{column("env", &BatchDependence::env),
                      column("experiment", &BatchDependence::experiment),
                      column("seed", &BatchDependence::seed),
                      column("states", &BatchDependence::states),
                      column("batch_size", &BatchDependence::batch_size),
                      column("mean_abs_difference", &BatchDependence::mean_abs_difference),
                      column("mean_abs_q", &BatchDependence::mean_abs_q),
                      column("action_disagreement", &BatchDependence::action_disagreement)};
  }
};

// `minibatches` minibatches of the run's agent.batch_size (the states); deterministic per run.
BatchDependence measure_batch_dependence(const std::filesystem::path& run_dir, std::int64_t minibatches,
                                         const std::vector<std::filesystem::path>& plugin_paths);

}  // namespace rle::engine
