// engine run's job, for the command line and the Python module: one run directory made (or
// continued), locked against a second writer, and trained into.
#pragma once

#include <filesystem>
#include <memory>
#include <vector>

#include "setup/config.hpp"
#include "train/trainer.hpp"

namespace rle::engine {

// A trainer for `plan`; a config value that a component refuses while it is built is reported at
// the value's place in the config.
std::unique_ptr<Trainer> build_trainer(Plan plan, int threads);

// Trains `plan` (whose registry the caller keeps) into OUT/NAME/seed_SEED, made for it, or emptied
// first with `overwrite`; BadInput before anything is written if the config cannot be built, the
// directory holds a run and `overwrite` is not set, or another process writes there. Returns it.
std::filesystem::path train_new_run(Plan plan, const std::filesystem::path& out, bool overwrite, int threads);

// Continues the interrupted run in `run_dir` exactly, from its config.toml and checkpoint.
void resume_run(const std::filesystem::path& run_dir, const std::vector<std::filesystem::path>& plugin_paths,
                int threads);

}  // namespace rle::engine
