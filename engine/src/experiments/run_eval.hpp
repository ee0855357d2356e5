// Evaluating finished runs from their directories: `engine eval` and the paper's Table 2.
#pragma once

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "train/evaluate.hpp"

namespace rle::engine {

struct RunEvaluation {
  std::string env_id, network;  // e.g. "Acrobot-v1", "tqn"
  std::vector<EvalEpisode> episodes;
};

// Greedy episodes of RUN_DIR/model_MODEL.pt on the run's own environment and time limit. The
// first reset takes `seed` (default: the run's evaluation stream). Writes
// RUN_DIR/eval_MODEL.csv and RUN_DIR/eval_MODEL_trace.csv. `observer`, if any, watches the episodes.
RunEvaluation evaluate_run(const std::filesystem::path& run_dir, const std::string& model, std::int64_t episodes,
                           std::optional<std::uint64_t> seed, const std::vector<std::filesystem::path>& plugin_paths,
                           EvalObserver* observer = nullptr);

// Table 2 as the paper computed it: every run under `sweep_dir` plays `episodes` greedy
// episodes with its `model` ("best", the paper's, or "final"); per (environment, experiment):
// R_mean over all episodes with a bootstrap CI over runs, and R_best, printed beside the paper's
// values. Reuses eval_MODEL.csv files already written.
void print_table(const std::filesystem::path& sweep_dir, std::int64_t episodes, const std::string& model,
                 const std::vector<std::filesystem::path>& plugin_paths, std::FILE* out = stdout);

}  // namespace rle::engine
