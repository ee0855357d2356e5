// engine study FILE.toml: a study described in a file (experiments x environments x seeds, the
// budget, the evaluations, the comparisons, the normalisation: study_file.hpp) run into one
// directory: an estimate of its time from a short timed run of each experiment, the sweep
// (resumable: finished runs are skipped), the report of both protocols, Table 2, the final models'
// batch dependence where asked, the figures and summary.md.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace rle::engine {

struct StudyOptions {
  std::vector<std::filesystem::path> file;   // exactly one
  std::optional<std::filesystem::path> out;  // default: studies/NAME
  int jobs = 1;
  std::string backend = "local";
  bool estimate_only = false;
  bool dry_run = false;  // check the file and every run's config, list them, run nothing
  std::string seeds;     // as engine sweep --seeds; overrides the file's
  std::vector<std::filesystem::path> plugin_paths;
};

// Returns the exit code: 0, 1 (a run or a step failed), 128 + signal (stopped; start it again).
int study(const StudyOptions& options);

}  // namespace rle::engine
