// engine sweep, study, eval, table, report: many runs, their evaluation and their statistics.
#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>

#include <fmt/format.h>

#include "cli/commands.hpp"
#include "errors.hpp"
#include "experiments/report.hpp"
#include "experiments/run_eval.hpp"
#include "experiments/study.hpp"
#include "experiments/sweep.hpp"
#include "io/run_lock.hpp"
#include "render/recorder.hpp"
#include "runtime/threads.hpp"

namespace fs = std::filesystem;

namespace rle::engine::cli {
namespace {

int run_sweep(const SweepOptions& o) { return sweep(o); }

struct EvalOptions {
  std::vector<std::string> run_dir;
  std::string model = "best";
  std::int64_t episodes = 20;
  std::optional<std::int64_t> seed;
  RecordOptions record;
  std::vector<fs::path> plugin_paths;
};

int eval(const EvalOptions& o) {
  if (o.run_dir.size() != 1) throw BadInput("engine eval: expected one RUN_DIR; see engine eval --help");
  configure_torch(1);
  std::optional<std::uint64_t> seed;
  if (o.seed) seed = static_cast<std::uint64_t>(*o.seed);
  const RunLock lock(o.run_dir[0]);  // eval_MODEL.csv and its trace are the run's files
  std::optional<FrameRecorder> recorder;
  if (o.record.any()) recorder.emplace(o.record);
  const auto result =
      evaluate_run(o.run_dir[0], o.model, o.episodes, seed, o.plugin_paths, recorder ? &*recorder : nullptr);
  double sum = 0, best = -INFINITY;
  for (const auto& e : result.episodes) sum += e.episode_return, best = std::max(best, e.episode_return);
  std::cout << fmt::format("{} model_{}.pt on {}: {} greedy episodes, mean return {:.2f}, best {:.2f} -> {}\n",
                           o.run_dir[0], o.model, result.env_id, result.episodes.size(), sum / result.episodes.size(),
                           best, (fs::path(o.run_dir[0]) / ("eval_" + o.model + ".csv")).string());
  if (o.record.frames_dir)
    std::cout << fmt::format("{} frames -> {}\n", recorder->frames_written(), o.record.frames_dir->string());
  if (o.record.video) std::cout << fmt::format("video -> {}\n", o.record.video->string());
  return 0;
}

struct TableOptions {
  std::vector<std::string> sweep_dir;
  std::int64_t episodes = 20;
  std::string model = "best";
  std::vector<fs::path> plugin_paths;
};

int table(const TableOptions& o) {
  if (o.sweep_dir.size() != 1) throw BadInput("engine table: expected one SWEEP_DIR; see engine table --help");
  configure_torch(1);
  print_table(o.sweep_dir[0], o.episodes, o.model, o.plugin_paths);
  return 0;
}

struct ReportCommand {
  ReportOptions options;
  std::vector<std::string> taus;  // ENV=T
};

// "CartPole-v1=500" as {"CartPole-v1", 500}.
std::pair<std::string, double> parse_tau(const std::string& text) {
  const auto eq = text.find('=');
  if (eq == std::string::npos || eq == 0) throw BadInput("--tau " + text + ": expected ENV=T, e.g. CartPole-v1=500");
  try {
    std::size_t used = 0;
    const double tau = std::stod(text.substr(eq + 1), &used);
    if (used == text.size() - eq - 1) return {text.substr(0, eq), tau};
  } catch (const std::exception&) {
  }
  throw BadInput("--tau " + text + ": T must be a number");
}

int run_report(const ReportCommand& command) {
  ReportOptions options = command.options;
  for (const auto& t : command.taus) {
    const auto [env, tau] = parse_tau(t);
    options.tau[env] = tau;
  }
  if (options.score == "best") configure_torch(1);
  report(options);
  return 0;
}

CLI::Validator one_of_final_best() {
  return CLI::Validator(
      [](std::string& s) -> std::string { return s == "final" || s == "best" ? "" : "must be final or best"; }, "",
      "final_or_best");
}

void add_sweep(CommandLine& cli) {
  auto o = std::make_shared<SweepOptions>();
  CLI::App& command =
      cli.add("sweep", "configs x grid points x seeds, each run its own process (local or SLURM)",
              R"(Expands CONFIG... x grid points x seeds into runs OUT/NAME[__GRID]/seed_SEED (the layout of
engine run) and runs them, each in its own process, --jobs at a time with cores / jobs threads
each. A stopped sweep started again skips finished runs and resumes interrupted ones. Writes
OUT/manifest.json (configs, seeds, grid, engine and plugin hashes, host, backend, times) and
logs in OUT/logs; prints a closing table. Exit code 1 if any run failed.)",
              o, run_sweep);
  add_positionals(command, o->configs, "CONFIG...");
  command
      .add_option("--seeds", o->seeds, "paper (the paper's 20), N (its first N), or a,b,c (default: each config's own)")
      ->type_name("S");
  add_repeatable(command, "--grid", o->grids, "TABLE.KEY=V1,V2",
                 "one grid axis (the runs are the product of all axes)");
  add_repeatable(command, "--set", o->sets, "TABLE.KEY=VALUE", "override one value in every run");
  add_count(command, "--jobs", o->jobs, 1, "N", "runs at a time");
  command.add_option("--backend", o->backend, "local, or slurm (one sbatch job array, then waits)")
      ->type_name("B")
      ->capture_default_str();
  command.add_option("--out", o->out, "the sweep directory")->type_name("DIR")->capture_default_str();
  add_plugin_path(command, o->plugin_paths);
}

void add_study(CommandLine& cli) {
  auto o = std::make_shared<StudyOptions>();
  CLI::App& command =
      cli.add("study", "a study described in a TOML file: estimate, sweep, report, Table 2, figures, summary.md",
              R"(Runs the study FILE.toml describes (docs/studies.md: experiments, each a config with {env}, a label
and --sets; environments; seeds; budget; evaluations during training; the pairs to compare; the
normalisation) into OUT (default studies/NAME): it prints and writes estimate.txt, the projected
time from a 5,000-step run of each experiment here; runs the sweep into OUT/runs (a second call
skips finished runs and resumes stopped ones); then writes the report of both protocols
(report.txt, report/), Table 2 of the best and of the final models (table2_best.txt,
table2_final.txt), the batch dependence of the final models it names (batch_dependence.csv),
the figures (figures/, with python3 and matplotlib) and summary.md. A bad study file is one line
naming the file, line and key, exit 2, before anything runs.)",
              o, study);
  add_positionals(command, o->file, "FILE.toml");
  command.add_option("--out", o->out, "the study directory (default: studies/NAME)")->type_name("DIR");
  add_count(command, "--jobs", o->jobs, 1, "N", "runs at a time");
  command.add_option("--backend", o->backend, "local, or slurm (one sbatch job array, then waits)")
      ->type_name("B")
      ->capture_default_str();
  command.add_flag("--estimate-only", o->estimate_only, "print and write the estimate, run nothing else");
  command.add_flag("--dry-run", o->dry_run, "check the file and every run's config, list the runs, run nothing");
  command.add_option("--seeds", o->seeds, "paper, N or a,b,c: every experiment's seeds instead of the file's")
      ->type_name("S");
  add_plugin_path(command, o->plugin_paths);
}

void add_eval(CommandLine& cli) {
  auto o = std::make_shared<EvalOptions>();
  CLI::App& command =
      cli.add("eval", "greedy episodes of a run's model, with a per-step Q-value trace",
              R"(Plays greedy episodes (argmax Q, network in eval mode) with a model of the run, on the run's
environment and time limit. Writes RUN_DIR/eval_MODEL.csv (episode,return,length) and
RUN_DIR/eval_MODEL_trace.csv (episode,t,max_q,reward) and prints the mean and best return.
With --frames, also the frames of the episodes as DIR/episode_EEE_step_TTTT.png (step 0: after
the reset; step t: after t steps; t as in the trace); with --video, every episode one after the
other in one animated GIF. --every K keeps every K-th frame of each episode for both. Both need an
environment that renders.)",
              o, eval);
  add_positionals(command, o->run_dir, "RUN_DIR");
  command.add_option("--model", o->model, "best, final, or any model_NAME.pt of the run")
      ->type_name("NAME")
      ->capture_default_str();
  add_count(command, "--episodes", o->episodes, 1, "N", "episodes to play");
  add_count(command, "--seed", o->seed, 0, "S", "seed of the first reset (default: the run's evaluation stream)");
  command.add_option("--frames", o->record.frames_dir, "write each episode's frames as PNG files in DIR")
      ->type_name("DIR");
  command.add_option("--video", o->record.video, "write the episodes as one animated GIF")->type_name("FILE.gif");
  add_count(command, "--every", o->record.every, 1, "K", "keep every K-th frame (for --frames and --video)");
  command.add_option("--fps", o->record.fps, "the GIF's frames per second")
      ->type_name("N")
      ->check(CLI::Range(1, GifWriter::max_fps))
      ->capture_default_str();
  add_plugin_path(command, o->plugin_paths);
}

void add_table(CommandLine& cli) {
  auto o = std::make_shared<TableOptions>();
  CLI::App& command =
      cli.add("table", "the paper's Table 2: every run's best model, 20 greedy episodes each",
              R"(The paper's Table 2 as it computed it: every finished run below SWEEP_DIR plays greedy episodes
with its best model (model_best.pt; --model final: model_final.pt); per environment and
experiment, R_mean is the mean return over all those episodes, with a 95% percentile-bootstrap
CI over runs, and R_best the best one, printed beside the paper's values. Runs that already have
eval_MODEL.csv with the right number of episodes are not played again.)",
              o, table);
  add_positionals(command, o->sweep_dir, "SWEEP_DIR");
  add_count(command, "--episodes", o->episodes, 1, "N", "episodes per run (the paper played 20)");
  command.add_option("--model", o->model, "the model each run plays")
      ->type_name("best|final")
      ->check(one_of_final_best())
      ->capture_default_str();
  add_plugin_path(command, o->plugin_paths);
}

void add_report(CommandLine& cli) {
  auto o = std::make_shared<ReportCommand>();
  ReportOptions& options = o->options;
  CLI::App& command =
      cli.add("report", "rliable statistics (IQM, median, mean, optimality gap, P(X > Y), curves)",
              R"(rliable statistics (Agarwal et al. 2021) of the runs below DIR... (any run or sweep directory) and
of paper logs (files ENV_NET_episodes.csv with seed,episode,score,length, as in data/paper):
median, IQM, mean and optimality gap with stratified-bootstrap 95% CIs, probability of
improvement, sample-efficiency curves and performance profiles. Two protocols, both reported:
  paper     as the paper's code: per environment and network, each seed's training scores
            resampled to the network's longest episode count, normalised (x - min) / (tau - min)
            with that network's own minimum; rliable's runs are episodes, its tasks seeds.
  standard  one score per run (mean greedy return of its final model, or --score best), runs =
            seeds, tasks = environments, one minimum per environment shared by all experiments;
            per environment, and over all of them for the experiments run on every one.
Runs are grouped by experiment: experiment.label, else the run name (a sweep's grid point
included); the paper's configs are labelled DQN and TQN. --compare A,B,... limits P(X > Y) to
the pairs of those experiments. Writes OUT/report.json and CSVs for every figure (tools/plot
draws them).)",
              o, run_report);
  add_positionals(command, options.inputs, "DIR...");
  add_repeatable(command, "--tau", o->taus, "ENV=T",
                 "target score of an environment (default: its spec's score target or reward threshold, as its "
                 "runs' summary.json records it; the paper's logs: targets.csv beside them)");
  add_count(command, "--reps", options.reps, 1, "N", "bootstrap replications");
  add_count(command, "--seed", options.seed, 0, "S", "seed of the bootstrap");
  options.jobs = allowed_cores();
  add_count(command, "--jobs", options.jobs, 1, "N",
            "threads for the bootstrap (default: the cores this process may use); the numbers are the same for any N");
  command.add_option("--score", options.score, "the standard protocol's model")
      ->type_name("final|best")
      ->check(one_of_final_best())
      ->capture_default_str();
  command.add_option("--compare", options.compare, "the experiments to compare pairwise (default: all)")
      ->type_name("A,B,...")
      ->delimiter(',');
  command.add_option("--out", options.out, "where to write")->type_name("DIR")->capture_default_str();
  add_plugin_path(command, options.plugin_paths);
}

}  // namespace

void add_experiment_commands(CommandLine& cli) {
  add_sweep(cli);
  add_study(cli);
  add_eval(cli);
  add_table(cli);
  add_report(cli);
}

}  // namespace rle::engine::cli
