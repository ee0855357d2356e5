#include "experiments/run_eval.hpp"
#include "contracts/components.hpp"

#include <algorithm>
#include <cmath>
#include <map>

#include <fmt/format.h>

#include "errors.hpp"
#include "experiments/stats.hpp"
#include "io/files.hpp"
#include "io/run_files.hpp"
#include "rle/environment.hpp"
#include "rle/network.hpp"
#include "setup/config.hpp"
#include "setup/load.hpp"
#include "train/model_io.hpp"

namespace fs = std::filesystem;

namespace rle::engine {
namespace {

// The paper's Table 2 (greedy play of each seed's best model, 20 episodes x 20 seeds), as
// data/paper/table2.csv installs it beside the engine; none if it is not there.
std::vector<PaperTableRow> paper_table() {
  const fs::path file = share_directory() / "paper" / kPaperTable;
  return fs::exists(file) ? read_rows<PaperTableRow>(file) : std::vector<PaperTableRow>{};
}

constexpr std::size_t kTableReps = 10'000;

double mean_of(const std::vector<double>& values) {
  double sum = 0;
  for (double v : values) sum += v;
  return sum / static_cast<double>(values.size());
}

// eval_MODEL.csv of a run, if it holds `episodes` episodes.
std::optional<std::vector<double>> cached_returns(const fs::path& file, std::int64_t episodes) {
  if (!fs::exists(file)) return std::nullopt;
  std::vector<double> returns;
  for (const auto& e : read_rows<EvalEpisodeRow>(file)) returns.push_back(e.episode_return);
  if (static_cast<std::int64_t>(returns.size()) != episodes) return std::nullopt;
  return returns;
}

}  // namespace

RunEvaluation evaluate_run(const fs::path& run_dir, const std::string& model, std::int64_t episodes,
                           std::optional<std::uint64_t> seed, const std::vector<fs::path>& plugin_paths,
                           EvalObserver* observer) {
  const RunFiles files(run_dir);
  const auto [registry, plan] = load_run_setup(run_dir, plugin_paths);
  auto env = make_environment(plan);
  auto network = make_network(plan, env->spec());
  load_model(*network, files.model(model));
  RunEvaluation result{env->spec().id, plan.network.component->name,
                       evaluate_greedy(*network, *env, {plan.env.component->name, plan.network.component->name},
                                       {.episodes = episodes,
                                        .seed = seed.value_or(eval_seed(plan.seed())),
                                        .max_episode_steps = plan.time_limit(env->spec()),
                                        .observer = observer})};
  write_eval_csv(files.eval(model), result.episodes);
  write_trace_csv(files.trace(model), result.episodes);
  return result;
}

void print_table(const fs::path& sweep_dir, std::int64_t episodes, const std::string& model,
                 const std::vector<fs::path>& plugin_paths, std::FILE* out) {
  if (!fs::is_directory(sweep_dir)) throw BadInput(sweep_dir.string() + ": no such directory");
  std::vector<fs::path> run_dirs;
  for (const auto& e : fs::recursive_directory_iterator(sweep_dir))
    if (e.path().filename() == RunFiles::kSummary) run_dirs.push_back(e.path().parent_path());
  std::sort(run_dirs.begin(), run_dirs.end());
  if (run_dirs.empty()) throw BadInput(sweep_dir.string() + ": no finished runs (no summary.json) below it");

  struct Group {
    std::vector<double> returns;
    std::vector<std::vector<double>> run_means;  // one row per run: its mean return (stats::ScoreMatrix)
  };
  std::map<std::pair<std::string, std::string>, Group> groups;
  const std::vector<PaperTableRow> paper = paper_table();
  for (const auto& dir : run_dirs) {
    const RunFiles files(dir);
    const Summary summary = read_summary(files.summary());
    const std::pair<std::string, std::string> key{summary.env, summary.experiment_label()};
    auto returns = cached_returns(files.eval(model), episodes);
    if (!returns) {
      returns.emplace();
      for (const auto& e : evaluate_run(dir, model, episodes, std::nullopt, plugin_paths).episodes)
        returns->push_back(e.episode_return);
    }
    auto& group = groups[key];
    group.returns.insert(group.returns.end(), returns->begin(), returns->end());
    group.run_means.push_back({mean_of(*returns)});
  }
  std::fprintf(out,
               "Table 2: greedy play of each run's %s model, %lld episodes per run; R_mean's 95%% CI: percentile "
               "bootstrap over runs (%zu replications, seed 0)\n",
               model.c_str(), static_cast<long long>(episodes), kTableReps);
  std::size_t width = 10;  // "EXPERIMENT"
  for (const auto& [key, group] : groups) width = std::max(width, key.second.size());
  std::fprintf(out, "%-16s %-*s %5s %10s %21s %10s   %12s %12s\n", "ENV", static_cast<int>(width), "EXPERIMENT", "RUNS",
               "R_mean", "R_mean 95% CI", "R_best", "paper R_mean", "paper R_best");
  for (const auto& [key, group] : groups) {
    double sum = 0, best = -INFINITY;
    for (double r : group.returns) sum += r, best = std::max(best, r);
    std::string paper_mean = "-", paper_best = "-";
    for (const auto& row : paper)
      if (key.first == row.env && key.second == row.experiment) {
        paper_mean = fmt::format("{:.2f}", row.mean);
        paper_best = fmt::format("{:.2f}", row.best);
      }
    // Every run plays the same number of episodes, so R_mean is the mean of the runs' means.
    const auto ci = stats::interval_estimate(stats::ScoreMatrix::from_runs(group.run_means), stats::Metric::mean,
                                             {.reps = kTableReps, .seed = 0});
    const std::string interval = fmt::format("[{:.2f}, {:.2f}]", ci.lower, ci.upper);
    std::fprintf(out, "%-16s %-*s %5zu %10.2f %21s %10.2f   %12s %12s\n", key.first.c_str(), static_cast<int>(width),
                 key.second.c_str(), group.run_means.size(), sum / group.returns.size(), interval.c_str(), best,
                 paper_mean.c_str(), paper_best.c_str());
  }
}

}  // namespace rle::engine
