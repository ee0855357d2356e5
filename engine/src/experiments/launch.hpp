// Many engine runs, each its own process (a crashing plugin loses one run): locally, at most
// `jobs` at a time, or as one SLURM job array (slurm.cpp); OUT/manifest.json records what ran and
// how each run ended, and a closing table sums them up. engine sweep and engine study plan the
// runs; this runs them.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace rle::engine {

class Registry;

// One run: what `engine run` is given, and where it writes.
struct RunSpec {
  std::filesystem::path config;
  std::string name;   // the run's experiment name: OUT/NAME/seed_SEED
  std::string label;  // its experiment label
  std::uint64_t seed = 0;
  std::vector<std::string> sets;  // --set, in order
  std::filesystem::path dir, log;
};

struct LaunchOptions {
  int jobs = 1;
  std::string backend = "local";  // local | slurm
  std::filesystem::path out;
  std::vector<std::filesystem::path> plugin_paths;
  int threads = 0;  // each run's; 0: the cores this process may use / jobs
};

// What manifest.json records of where the runs came from.
struct ManifestHeader {
  std::string command;  // "sweep", "study FILE"
  std::vector<std::filesystem::path> configs;
  std::vector<std::string> sets, grid;
  std::vector<std::uint64_t> seeds;
  std::vector<std::string> plugin_hashes;  // "NAME VERSION FILE SHA256" of every component found
};

// How one run ended: done, skipped (already done), failed (exit N), stopped, not run.
struct Outcome {
  std::string status;
  double seconds = 0;
};

// Every earlier start of a launch into a directory, (started_at, finished_at), from its
// manifest.json: none without one; BadInput naming the file if it is not a manifest.
std::vector<std::pair<std::string, std::string>> read_manifest_starts(const std::filesystem::path& manifest);

// The plugins a set of runs can use, as the manifest lists them.
std::vector<std::string> plugin_hashes(const Registry& registry);

// Runs every run that has not finished (resuming checkpointed ones, skipping finished ones), with
// options.threads threads each; writes OUT/manifest.json (when it starts and ends; the first start
// and every start's own times kept across restarts) and OUT/logs/; prints the closing table.
// Returns 0 (every run finished), 1 (some failed) or 128 + signal (stopped).
int launch(const std::vector<RunSpec>& runs, const LaunchOptions& options, const ManifestHeader& header);

// One run in a process of its own, waited for (engine study's timed runs); its log at run.log.
Outcome run_one(const RunSpec& run, const LaunchOptions& options, int threads);

// The argv of `engine run` for a run: fresh, or --resume of its checkpoint (used by the backends).
std::vector<std::string> run_command(const RunSpec& run, const LaunchOptions& options, int threads);

// SLURM backend (slurm.cpp): one job array, one task per pending run, then waits for it; returns
// the signal of a stop request (0: none).
int run_slurm(const std::vector<RunSpec>& runs, const LaunchOptions& options, int threads,
              std::vector<Outcome>& outcomes);

}  // namespace rle::engine
