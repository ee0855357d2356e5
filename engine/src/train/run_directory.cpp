#include "train/run_directory.hpp"

#include "errors.hpp"
#include "io/run_files.hpp"
#include "io/run_lock.hpp"
#include "setup/load.hpp"

namespace fs = std::filesystem;

namespace rle::engine {

std::unique_ptr<Trainer> build_trainer(Plan plan, int threads) {
  const Plan located = plan;
  try {
    return std::make_unique<Trainer>(std::move(plan), threads);
  } catch (const ConfigError& e) {
    located.rethrow_located(e);
  }
}

fs::path train_new_run(Plan plan, const fs::path& out, bool overwrite, int threads) {
  const fs::path run_dir = out / plan.name() / ("seed_" + std::to_string(plan.seed()));
  auto trainer = build_trainer(std::move(plan), threads);
  std::error_code ec;
  const bool existed = fs::exists(run_dir, ec);
  fs::create_directories(run_dir, ec);
  if (ec) throw BadInput(run_dir.string() + ": cannot create run directory: " + ec.message());
  const RunLock lock(run_dir);  // before looking into it: another writer may be at work there
  std::vector<fs::path> contents;
  for (const auto& entry : fs::directory_iterator(run_dir))
    if (entry.path() != RunFiles(run_dir).lock()) contents.push_back(entry.path());
  if (existed && !contents.empty()) {
    if (!overwrite)
      throw BadInput("run directory " + run_dir.string() + " already exists (use --overwrite or another --out)");
    for (const auto& path : contents) fs::remove_all(path);
  }
  trainer->run(run_dir, /*resume=*/false);
  return run_dir;
}

void resume_run(const fs::path& run_dir, const std::vector<fs::path>& plugin_paths, int threads) {
  const RunFiles files(run_dir);
  if (!fs::is_directory(run_dir))
    throw BadInput("run directory " + run_dir.string() + " has no checkpoint to resume from");
  const RunLock lock(run_dir);
  if (files.finished()) throw BadInput("run directory " + run_dir.string() + " is already complete");
  if (!fs::exists(files.checkpoint()))
    throw BadInput("run directory " + run_dir.string() + " has no checkpoint to resume from");
  auto [registry, plan] = load_setup(files.config(), {}, plugin_paths);
  build_trainer(std::move(plan), threads)->run(run_dir, /*resume=*/true);
}

}  // namespace rle::engine
