// engine report: rliable statistics of runs, sweeps and the paper's own logs, under two protocols.
//   paper:    as the paper's plotting code applied rliable: per environment and network, each seed's
//             training-episode scores resampled to the network's longest episode count, normalised
//             with that network's own minimum, episodes as rliable's runs and seeds as its tasks.
//   standard: one score per run (the mean greedy return of its final or best model), runs = seeds,
//             environments = tasks, one normalisation minimum per environment shared by all
//             experiments; per environment, and over all environments for the experiments run on
//             every one (a warning names the others).
// Runs are grouped by experiment: the label their summary.json records (experiment.label, else
// the run name, a sweep's grid point included).
#pragma once

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace rle::engine {

struct ReportOptions {
  std::vector<std::filesystem::path> inputs;  // run or sweep directories, or directories of paper logs
  // Per environment; by default the one its runs name (EnvSpec::score_target in summary.json, or
  // an older run's reward threshold) or the paper's logs' targets.csv names.
  std::map<std::string, double> tau;
  std::size_t reps = 50'000;
  std::uint64_t seed = 0;
  int jobs = 1;  // threads for the bootstrap; the numbers do not depend on it
  std::filesystem::path out = "report";
  std::string score = "final";       // standard protocol: the eval of model_final (eval.csv) or model_best
  std::vector<std::string> compare;  // the experiments whose pairs get P(X > Y); empty: every pair
  std::vector<std::pair<std::string, std::string>> pairs;  // or exactly these (x, y) pairs
  std::vector<std::filesystem::path> plugin_paths;
  std::FILE* output = stdout;  // where the tables are printed
};

// Prints the tables, writes OUT/report.json and one CSV per figure.
void report(const ReportOptions& options);

}  // namespace rle::engine
