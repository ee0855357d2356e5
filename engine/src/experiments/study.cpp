#include "experiments/study.hpp"

#include <cstdio>
#include <cstdlib>
#include <map>
#include <set>

#include <fmt/format.h>

#include "errors.hpp"
#include "experiments/batch_dependence.hpp"
#include "experiments/launch.hpp"
#include "experiments/report.hpp"
#include "experiments/run_eval.hpp"
#include "experiments/study_file.hpp"
#include "experiments/study_summary.hpp"
#include "experiments/sweep.hpp"
#include "io/files.hpp"
#include "io/run_files.hpp"
#include "runtime/threads.hpp"
#include "setup/config.hpp"
#include "setup/load.hpp"

namespace fs = std::filesystem;

namespace rle::engine {
namespace {

// The steps of an experiment's timed run for the estimate (its whole budget if that is shorter).
constexpr std::int64_t kEstimateSteps = 5'000;

// One experiment on one environment: its runs (one per seed) and its budget.
struct Cell {
  const StudyExperiment* experiment;
  std::string env;
  fs::path config;
  std::vector<std::string> sets;
  std::int64_t total_timesteps = 0;
  std::vector<RunSpec> runs;
};

std::string replace_env(std::string pattern, const std::string& env) {
  for (auto at = pattern.find("{env}"); at != std::string::npos; at = pattern.find("{env}", at + env.size()))
    pattern.replace(at, 5, env);
  return pattern;
}

// Every experiment on every environment, each run checked (config, --set, plugins) before any
// starts: a config that does not load is bad input naming the study file's experiment.
std::vector<Cell> plan(const StudyFile& s, const StudyOptions& options, const fs::path& out,
                       std::vector<std::string>& hashes) {
  const std::vector<std::uint64_t> overridden =
      options.seeds.empty() ? std::vector<std::uint64_t>{} : parse_seeds(options.seeds);
  std::vector<Cell> cells;
  for (const auto& e : s.experiments)
    for (const auto& env : s.environments) {
      Cell cell{&e, env, (s.file.parent_path() / replace_env(e.config, env)).lexically_normal(), e.sets, 0, {}};
      if (s.eval_freq > 0)
        cell.sets.insert(cell.sets.end(), {"experiment.eval_freq=" + std::to_string(s.eval_freq),
                                           "experiment.eval_freq_episodes=" + std::to_string(s.eval_episodes)});
      if (s.total_timesteps.count(env))
        cell.sets.push_back("experiment.total_timesteps=" + std::to_string(s.total_timesteps.at(env)));
      try {
        const auto [registry, plan] = load_setup(cell.config, {cell.sets, std::nullopt}, options.plugin_paths);
        cell.total_timesteps = plan.experiment_config().total_timesteps;
        if (hashes.empty()) hashes = plugin_hashes(registry);
      } catch (const BadInput& error) {
        throw BadInput(fmt::format("{}: experiment '{}' on {}: {}", e.origin, e.label, env, error.what()));
      }
      const auto& seeds = !overridden.empty()                  ? overridden
                          : s.seeds_per_environment.count(env) ? s.seeds_per_environment.at(env)
                                                               : s.seeds;
      const std::string name = e.name + "_" + env;
      for (const auto seed : seeds)
        cell.runs.push_back({cell.config, name, e.label, seed, cell.sets,
                             out / "runs" / name / ("seed_" + std::to_string(seed)),
                             out / "logs" / (name + "_seed_" + std::to_string(seed) + ".log")});
      cells.push_back(std::move(cell));
    }
  return cells;
}

std::string duration(double seconds) {
  const auto minutes = static_cast<long long>(seconds / 60 + 0.5);
  return minutes >= 60 ? fmt::format("{} h {:02} min", minutes / 60, minutes % 60) : fmt::format("{} min", minutes);
}

// A short timed run of each experiment that has runs left, scaled to its budget, and what the
// remaining runs take on `jobs` jobs: printed and written to OUT/estimate.txt.
void estimate(const std::vector<Cell>& cells, const StudyOptions& options, const fs::path& out, int threads) {
  const fs::path scratch = out / "estimate";
  std::string text =
      fmt::format("{:<32} {:<14} {:>9} {:>9} {:>6}\n", "EXPERIMENT", "ENVIRONMENT", "STEPS/S", "S/RUN", "LEFT");
  double total = 0;
  std::size_t left_runs = 0;
  for (const auto& cell : cells) {
    std::size_t left = 0;
    for (const auto& run : cell.runs) left += !RunFiles(run.dir).finished();
    if (left == 0) {
      text += fmt::format("{:<32} {:<14} {:>9} {:>9} {:>6}\n", cell.experiment->label, cell.env, "-", "-", 0);
      continue;
    }
    const std::int64_t steps = std::min(cell.total_timesteps, kEstimateSteps);
    auto sets = cell.sets;
    sets.insert(sets.end(), {"experiment.total_timesteps=" + std::to_string(steps), "experiment.eval_freq=0",
                             "experiment.eval_episodes=0"});
    const RunSpec timed{cell.config,
                        cell.runs.front().name,
                        cell.experiment->label,
                        1,
                        sets,
                        scratch / cell.runs.front().name / "seed_1",
                        scratch / (cell.runs.front().name + ".log")};
    fs::remove_all(timed.dir);
    const Outcome outcome = run_one(timed, {1, "local", scratch, options.plugin_paths}, threads);
    if (outcome.status != "done")
      throw RunFailure("study: the timed run of '" + cell.experiment->label + "' on " + cell.env + " " +
                       outcome.status + " (see " + timed.log.string() + ")");
    const Summary summary = read_summary(RunFiles(timed.dir).summary());
    const double loop = summary.timing.wall_time_s,
                 per_run = loop * static_cast<double>(cell.total_timesteps) / static_cast<double>(steps) +
                           (outcome.seconds - loop);
    total += per_run * static_cast<double>(left), left_runs += left;
    text += fmt::format("{:<32} {:<14} {:>9.0f} {:>9.1f} {:>6}\n", cell.experiment->label, cell.env,
                        static_cast<double>(steps) / loop, per_run, left);
  }
  fs::remove_all(scratch);
  text += fmt::format(
      "{} runs left: about {} on {} job(s), {} thread(s) each (from {}-step runs here; "
      "evaluations during training not counted)\n",
      left_runs, duration(total / options.jobs), options.jobs, threads, kEstimateSteps);
  std::fputs(text.c_str(), stderr);
  write_file_atomic(out / "estimate.txt", text);
}

// What `print` prints, also written to `file`.
template <class Print>
void tee(const fs::path& file, Print print) {
  char* buffer = nullptr;
  std::size_t size = 0;
  std::FILE* memory = open_memstream(&buffer, &size);
  if (!memory) throw RunFailure("study: cannot capture output for " + file.string());
  try {
    print(memory);
  } catch (...) {
    std::fclose(memory);
    std::free(buffer);
    throw;
  }
  std::fclose(memory);
  const std::string text(buffer, size);
  std::free(buffer);
  std::fputs(text.c_str(), stdout);
  write_file_atomic(file, text);
}

// tools/plot beside the engine: share/rle/plot of its prefix (installed, and in the build tree).
std::optional<fs::path> plot_script() {
  const fs::path script = share_directory() / "plot";
  if (fs::is_regular_file(script)) return script.lexically_normal();
  return std::nullopt;
}

// The figures of the report and the runs; a note instead where they cannot be drawn.
std::string figures(const fs::path& out) {
  const auto script = plot_script();
  if (!script) return "tools/plot was not found beside the engine (share/rle/plot): no figures drawn";
  const fs::path log = out / "logs" / "plot.log";
  const std::string command =
      fmt::format("'{}' --report '{}' --runs '{}' --out '{}' --formats png > '{}' 2>&1", script->string(),
                  (out / "report").string(), (out / "runs").string(), (out / "figures").string(), log.string());
  if (std::system(command.c_str()) != 0) return "tools/plot failed (see " + log.string() + "): figures not drawn";
  return "";
}

}  // namespace

int study(const StudyOptions& options) {
  if (options.file.size() != 1) throw BadInput("engine study: expected one FILE.toml; see engine study --help");
  const StudyFile s = read_study(options.file[0]);
  const fs::path out = options.out.value_or(fs::path("studies") / s.name);
  std::vector<std::string> hashes;
  const std::vector<Cell> cells = plan(s, options, out, hashes);
  std::vector<RunSpec> runs;
  std::set<std::uint64_t> seeds;
  std::vector<fs::path> configs;
  for (const auto& cell : cells) {
    runs.insert(runs.end(), cell.runs.begin(), cell.runs.end());
    configs.push_back(cell.config);
    for (const auto& run : cell.runs) seeds.insert(run.seed);
  }
  if (options.dry_run) {
    for (const auto& cell : cells) {
      std::string sets;
      for (const auto& set : cell.sets) sets += " --set " + set;
      std::printf("%s on %s: %s%s (%zu seeds, %lld steps)\n", cell.experiment->label.c_str(), cell.env.c_str(),
                  cell.config.string().c_str(), sets.c_str(), cell.runs.size(),
                  static_cast<long long>(cell.total_timesteps));
    }
    std::fprintf(stderr, "study %s: ok: %zu runs\n", s.name.c_str(), runs.size());
    return 0;
  }
  fs::create_directories(out);
  // One thread a run (the jobs are the parallelism), so that no number depends on the machine's cores.
  const int threads = 1;
  if (!options.dry_run)
    std::fprintf(stderr, "study %s: %zu runs (%zu experiments x %zu environments, %zu seeds), %d at a time -> %s\n",
                 s.name.c_str(), runs.size(), s.experiments.size(), s.environments.size(), seeds.size(), options.jobs,
                 out.string().c_str());
  estimate(cells, options, out, threads);
  if (options.estimate_only) return 0;

  const ManifestHeader header{"study " + fs::absolute(s.file).lexically_normal().string(),
                              configs,
                              {},
                              {},
                              {seeds.begin(), seeds.end()},
                              hashes};
  if (const int code = launch(runs, {options.jobs, options.backend, out, options.plugin_paths, threads}, header);
      code != 0) {
    std::fprintf(stderr, "study: %s; start the study again to finish its runs before the report\n",
                 code > 128 ? "stopped" : "some runs failed");
    return code;
  }

  ReportOptions report_options;
  report_options.inputs = {out / "runs"};
  report_options.tau = s.tau;
  report_options.reps = static_cast<std::size_t>(s.reps);
  report_options.jobs = allowed_cores();
  report_options.out = out / "report";
  report_options.score = s.score;
  report_options.pairs = s.compare;
  report_options.plugin_paths = options.plugin_paths;
  tee(out / "report.txt", [&](std::FILE* file) {
    report_options.output = file;
    report(report_options);
  });
  for (const char* model : {"best", "final"})
    tee(out / fmt::format("table2_{}.txt", model),
        [&](std::FILE* file) { print_table(out / "runs", s.table_episodes, model, options.plugin_paths, file); });
  std::vector<BatchDependence> dependence;
  for (const auto& run : runs)
    if (std::find(s.batch_dependence.begin(), s.batch_dependence.end(), run.label) != s.batch_dependence.end())
      dependence.push_back(measure_batch_dependence(run.dir, s.batch_dependence_minibatches, options.plugin_paths));
  if (!dependence.empty()) write_file_atomic(out / "batch_dependence.csv", csv_text(dependence));
  const std::string figure_note = figures(out);
  if (!figure_note.empty()) std::fprintf(stderr, "study: %s\n", figure_note.c_str());
  write_study_summary(s, out, dependence, figure_note);
  std::fprintf(stderr,
               "study %s: wrote %s/{summary.md,report.txt,report/,table2_best.txt,table2_final.txt%s,figures/}\n",
               s.name.c_str(), out.string().c_str(), dependence.empty() ? "" : ",batch_dependence.csv");
  return 0;
}

}  // namespace rle::engine
