// summary.json: what a finished run did (returns, best model, evaluation), what it ran (versions,
// build fingerprint, every plugin's name, version, file and SHA-256) and, in `timing`, where and
// how fast: everything outside `timing` is a function of config, seed and build.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "train/counters.hpp"
#include "train/evaluate.hpp"
#include "train/profile.hpp"

namespace rle {
struct EnvSpec;
}  // namespace rle

namespace rle::engine {

struct Plan;

struct RunSummary {
  const Plan& plan;
  const EnvSpec& spec;
  const Counters& counters;
  std::int64_t parameter_count;
  const std::vector<EvalEpisode>& eval;
  std::uint64_t eval_seed;
  int threads;
  const Profile& profile;  // this segment's training loop
  std::string final_model_sha256;
};

// The mean return of the evaluation episodes; NaN when there were none.
double eval_mean(const std::vector<EvalEpisode>& eval);

// Written atomically.
void write_summary(const std::filesystem::path& file, const RunSummary& run);

}  // namespace rle::engine
