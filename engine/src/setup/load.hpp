// What every command that reads a config does first: load the file (and what it extends), apply
// the command line's overrides, load the plugins of the search path, refuse a file that is not a
// usable plugin, and resolve every table against what the engine and the chosen plugins declare.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "setup/config.hpp"
#include "setup/registry.hpp"

namespace rle::engine {

struct Overrides {
  std::vector<std::string> sets;     // --set TABLE.KEY=VALUE, applied in order
  std::optional<std::int64_t> seed;  // --seed: experiment.seed
};

// The plan and the registry that owns the components it points at (moving a Setup keeps them).
struct Setup {
  Registry registry;
  Plan plan;
};

// Throws BadInput naming the file, key or plugin at fault.
Setup load_setup(const std::filesystem::path& config, const Overrides& overrides,
                 const std::vector<std::filesystem::path>& plugin_paths);
// The same for a run directory's resolved RUN_DIR/config.toml; BadInput if it has none.
Setup load_run_setup(const std::filesystem::path& run_dir, const std::vector<std::filesystem::path>& plugin_paths);

}  // namespace rle::engine
