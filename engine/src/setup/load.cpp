#include "setup/load.hpp"

#include "errors.hpp"
#include "io/run_files.hpp"

namespace fs = std::filesystem;

namespace rle::engine {

Setup load_setup(const fs::path& config, const Overrides& overrides, const std::vector<fs::path>& plugin_paths) {
  RawConfig raw = load_config(config);
  for (const auto& s : overrides.sets) apply_override(raw, s);
  if (overrides.seed) set_value(raw, "experiment", "seed", *overrides.seed, "--seed");
  Registry registry(plugin_search_path(plugin_paths, raw.plugin_paths));
  registry.require_no_rejected();
  Plan plan = resolve(raw, registry);
  return {std::move(registry), std::move(plan)};
}

Setup load_run_setup(const fs::path& run_dir, const std::vector<fs::path>& plugin_paths) {
  const fs::path config = RunFiles(run_dir).config();
  if (!fs::is_regular_file(config)) throw BadInput(run_dir.string() + ": not a run directory (no config.toml)");
  return load_setup(config, {}, plugin_paths);
}

}  // namespace rle::engine
