// engine sweep: configs x grid points x seeds, each run its own process, locally or on SLURM.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace rle::engine {

struct SweepOptions {
  std::vector<std::filesystem::path> configs;
  std::vector<std::string> sets;   // --set, for every run
  std::vector<std::string> grids;  // --grid table.key=v1,v2,...: one axis each
  std::string seeds;               // "paper", N (the first N paper seeds), "a,b,c", or "" (each config's own)
  int jobs = 1;
  std::string backend = "local";  // local | slurm
  std::filesystem::path out = "runs";
  std::vector<std::filesystem::path> plugin_paths;
};

// The paper's seeds: 1693526400 + k * 86400, k = 0..19.
std::vector<std::uint64_t> paper_seeds(std::size_t n = 20);
// Parses --seeds; throws BadInput on anything else.
std::vector<std::uint64_t> parse_seeds(const std::string& text);

// Runs the sweep; returns the process exit code (0: every run finished, 1: some failed,
// 128 + signal when interrupted). Bad input throws BadInput before any run starts.
int sweep(const SweepOptions& options);

}  // namespace rle::engine
