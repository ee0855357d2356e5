// A study file (engine study FILE.toml): experiments x environments x seeds, the budget, the
// evaluations, the comparisons and the normalisation. docs/studies.md documents the format;
// configs/studies/ holds examples.
//
//   [study]
//   environments = ["acrobot", "cartpole"]   # what {env} stands for in each experiment's config
//   seeds = "paper"                          # "paper", N (the first N of them) or [a, b, c]
//   eval_freq = 10000                        # greedy evaluations during training every N steps
//   compare = [["TQN", "DQN"]]               # the pairs P(X > Y) is computed for
//   [[experiment]]
//   label = "DQN"
//   config = "../dqn_{env}.toml"             # relative to the study file
//   set = ["agent.double_q=true"]            # --set for every run of the experiment
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace rle::engine {

struct StudyExperiment {
  std::string label, name;  // name: the runs' names are NAME_ENV (default: the label, as a name)
  std::string config;       // the config's path, {env} for each environment's name
  std::vector<std::string> sets;
  std::string origin;  // file:line:column of its [[experiment]]
};

struct StudyFile {
  std::filesystem::path file;
  std::string name;  // the study's (default: the file's stem)
  std::vector<std::string> environments;
  std::vector<std::uint64_t> seeds;  // default: the paper's 20
  std::map<std::string, std::vector<std::uint64_t>> seeds_per_environment;
  std::map<std::string, std::int64_t> total_timesteps;  // per environment (default: each config's own)
  std::int64_t eval_freq = 0, eval_episodes = 5;        // evaluations during training
  std::int64_t table_episodes = 20;                     // engine table's episodes per run
  std::int64_t reps = 50'000;                           // the report's bootstrap replications
  std::string score = "final";                          // the standard protocol's model
  std::vector<std::pair<std::string, std::string>> compare;
  std::map<std::string, double> tau;  // per environment id
  std::vector<std::string> batch_dependence;
  std::int64_t batch_dependence_minibatches = 10;
  std::vector<StudyExperiment> experiments;
  std::map<std::string, std::string> origins;  // "study.KEY" -> file:line:column, for later errors
};

// Reads and checks a study file: BadInput naming the file, line and column of what is wrong (a
// key, a type, a value, an experiment or environment it names), with a "did you mean".
StudyFile read_study(const std::filesystem::path& file);

}  // namespace rle::engine
