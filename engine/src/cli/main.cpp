// engine: the rle command line. A failure ends in one line on stderr and the exit code of its kind
// (errors.hpp): 2 for bad input, 1 for a run-time failure, 128 + signal when stopped.
#include <signal.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "runtime/blas.hpp"
#include "errors.hpp"
#include "setup/config.hpp"
#include "io/json.hpp"
#include "train/model_io.hpp"
#include "io/output.hpp"
#include "setup/load.hpp"
#include "setup/registry.hpp"
#include "experiments/report.hpp"
#include "experiments/run_eval.hpp"
#include "experiments/sweep.hpp"
#include "rle/error.hpp"
#include "train/trainer.hpp"

namespace fs = std::filesystem;
using namespace rle;
using namespace rle::engine;

namespace {

constexpr const char* kMainHelp = R"(usage: engine COMMAND [ARGS]

rle trains DQN-family agents whose environment, Q-network, replay buffer and explorer are
plugins chosen by name in a TOML config.

commands:
  run CONFIG        train one run and write its run directory
  validate CONFIG   check a config and the plugins it names, write nothing
  plugins           list the plugins found (and files rejected), or --describe NAME
  sweep CONFIG...   configs x grid points x seeds, each run its own process (local or SLURM)
  eval RUN_DIR      greedy episodes of a run's model, with a per-step Q-value trace
  table SWEEP_DIR   the paper's Table 2: every run's best model, 20 greedy episodes each
  report DIR...     rliable statistics (IQM, median, mean, optimality gap, P(X > Y), curves)
  export RUN_DIR    write a run's model as a named-tensor JSON state dict (PyTorch names)
  import RUN_DIR F  load a named-tensor JSON state dict into a model file of the run

engine COMMAND --help shows a command's options. Exit codes: 0 ok, 1 runtime failure,
2 bad input (config, plugin, command line).
)";

constexpr const char* kRunHelp = R"(usage: engine run CONFIG [options]
       engine run --resume RUN_DIR [--threads N] [--plugin-path PATH]...

Trains one run of CONFIG and writes OUT/NAME/seed_SEED/: config.toml (resolved), episodes.csv,
updates.csv, eval.csv, summary.json, model_best.pt, model_final.pt, and while it runs
checkpoint.rle. SIGINT or SIGTERM writes a checkpoint and exits with 130 or 143; --resume
continues such a run (or one killed after a periodic checkpoint) exactly where it stood.

options:
  --set TABLE.KEY=VALUE   override one config value (repeatable); VALUE is TOML, or a bare string
  --seed N                override experiment.seed
  --out DIR               parent of the run directories (default: runs)
  --overwrite             replace an existing run directory
  --resume RUN_DIR        continue the interrupted run in RUN_DIR (its config.toml and checkpoint)
  --threads N             intra-op threads (default: 1; run seeds in parallel processes instead)
  --plugin-path PATH      a plugin file or directory searched first (repeatable)
)";

constexpr const char* kValidateHelp = R"(usage: engine validate CONFIG [options]

Loads CONFIG (following `extends`), applies overrides, finds every plugin it names, checks every
key against what the engine and the plugins declare, and builds the components. Writes nothing.

options:
  --set TABLE.KEY=VALUE   override one config value (repeatable)
  --seed N                override experiment.seed
  --print                 print the resolved config
  --plugin-path PATH      a plugin file or directory searched first (repeatable)
)";

constexpr const char* kPluginsHelp = R"(usage: engine plugins [options]

Lists every component found on the plugin search path (kind, name, version, file) and every
file that was rejected, with the reason. Search order: --plugin-path, $RLE_PLUGIN_PATH
(colon-separated), then the plugins installed with the engine.

options:
  --describe NAME         show NAME's description and declared config keys with defaults
  --plugin-path PATH      a plugin file or directory searched first (repeatable)
)";

constexpr const char* kExportHelp = R"(usage: engine export RUN_DIR [options]

Writes the run's model as JSON: {"n_parameters": N, "state_dict": {NAME: {"shape": [...],
"values": [...]}}}, PyTorch parameter names and row-major float32 values in round-trip
precision. In Python: net.load_state_dict({k: torch.tensor(v["values"]).view(v["shape"])
for k, v in json.load(f)["state_dict"].items()}).

options:
  --model NAME            best, final (default) or any model_NAME.pt of the run
  --out FILE              write there instead of stdout
  --plugin-path PATH      a plugin file or directory searched first (repeatable)
)";

constexpr const char* kImportHelp = R"(usage: engine import RUN_DIR STATE_DICT.json [options]

Loads a named-tensor JSON state dict (the form `engine export` writes, e.g. from PyTorch) into the
run's network, checking every name and shape, and saves it as RUN_DIR/model_NAME.pt.

options:
  --model NAME            the model file to write (default: imported)
  --overwrite             replace an existing model file
  --plugin-path PATH      a plugin file or directory searched first (repeatable)
)";

constexpr const char* kSweepHelp = R"(usage: engine sweep CONFIG... [options]

Expands CONFIG... x grid points x seeds into runs OUT/NAME[__GRID]/seed_SEED (the layout of
engine run) and runs them, each in its own process, --jobs at a time with cores / jobs threads
each. A stopped sweep started again skips finished runs and resumes interrupted ones. Writes
OUT/manifest.json (configs, seeds, grid, engine and plugin hashes, host, backend, times) and
logs in OUT/logs; prints a closing table. Exit code 1 if any run failed.

options:
  --seeds S               paper (the paper's 20), N (its first N), or a,b,c (default: each config's own)
  --grid TABLE.KEY=V1,V2  one grid axis (repeatable; the runs are the product of all axes)
  --set TABLE.KEY=VALUE   override one value in every run (repeatable)
  --jobs N                runs at a time (default 1)
  --backend B             local (default) or slurm (one sbatch job array, then waits)
  --out DIR               the sweep directory (default: runs)
  --plugin-path PATH      a plugin file or directory searched first (repeatable)
)";

constexpr const char* kEvalHelp = R"(usage: engine eval RUN_DIR [options]

Plays greedy episodes (argmax Q, network in eval mode) with a model of the run, on the run's
environment and time limit. Writes RUN_DIR/eval_MODEL.csv (episode,return,length) and
RUN_DIR/eval_MODEL_trace.csv (episode,t,max_q,reward) and prints the mean and best return.

options:
  --model NAME            best (default), final, or any model_NAME.pt of the run
  --episodes N            episodes to play (default 20)
  --seed S                seed of the first reset (default: the run's evaluation stream)
  --plugin-path PATH      a plugin file or directory searched first (repeatable)
)";

constexpr const char* kTableHelp = R"(usage: engine table SWEEP_DIR [options]

The paper's Table 2 as it computed it: every finished run below SWEEP_DIR plays greedy episodes
with its best model (model_best.pt); per environment and network, R_mean is the mean return
over all those episodes and R_best the best one, printed beside the paper's values. Runs that
already have eval_best.csv with the right number of episodes are not played again.

options:
  --episodes N            episodes per run (default 20, as the paper)
  --plugin-path PATH      a plugin file or directory searched first (repeatable)
)";

constexpr const char* kReportHelp = R"(usage: engine report DIR... [options]

rliable statistics (Agarwal et al. 2021) of the runs below DIR... (any run or sweep directory) and
of paper logs (files ENV_NET_episodes.csv with seed,episode,score,length, as in ../shared/paper):
median, IQM, mean and optimality gap with stratified-bootstrap 95% CIs, probability of
improvement, sample-efficiency curves and performance profiles. Two protocols, both reported:
  paper     as the paper's code: per environment and network, each seed's training scores
            resampled to the network's longest episode count, normalised (x - min) / (tau - min)
            with that network's own minimum; rliable's runs are episodes, its tasks seeds.
  standard  one score per run (mean greedy return of its final model, or --score best), runs =
            seeds, tasks = environments, one minimum per environment shared by all algorithms.
Writes OUT/report.json and CSVs for every figure (tools/plot draws them).

options:
  --tau ENV=T             target score of an environment (default: CartPole-v1 500, Acrobot-v1
                          -100, LunarLander-v2 200); repeatable
  --reps N                bootstrap replications (default 50000)
  --seed S                seed of the bootstrap (default 0)
  --score final|best      the standard protocol's model (default final)
  --out DIR               where to write (default: report)
  --plugin-path PATH      a plugin file or directory searched first (repeatable)
)";

struct Args {
  std::vector<std::string> positional;
  std::vector<std::string> sets;
  std::vector<fs::path> plugin_paths;
  std::vector<std::string> grids, taus;
  std::optional<std::string> seed, out, threads, describe, model, resume, episodes, seeds, jobs, backend, reps, score;
  bool overwrite = false, print = false, help = false;
};

Args parse_args(const std::string& command, int argc, char** argv, const std::vector<std::string>& allowed) {
  Args args;
  for (int i = 0; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg.size() < 2 || arg.substr(0, 2) != "--") {
      args.positional.push_back(arg);
      continue;
    }
    std::optional<std::string> inline_value;
    if (auto eq = arg.find('='); eq != std::string::npos) inline_value = arg.substr(eq + 1), arg = arg.substr(0, eq);
    const std::string name = arg.substr(2);
    if (std::find(allowed.begin(), allowed.end(), name) == allowed.end() && name != "help") {
      std::vector<std::string> options;
      for (const auto& a : allowed) options.push_back("--" + a);
      throw BadInput("engine " + command + ": unknown option '" + arg + "'" + did_you_mean(arg, options) +
                       "; see engine " + command + " --help");
    }
    auto value = [&]() -> std::string {
      if (inline_value) return *inline_value;
      if (i + 1 >= argc) throw BadInput("engine " + command + ": option '" + arg + "' needs a value");
      return argv[++i];
    };
    if (name == "help") args.help = true;
    else if (name == "overwrite") args.overwrite = true;
    else if (name == "print") args.print = true;
    else if (name == "set") args.sets.push_back(value());
    else if (name == "plugin-path") args.plugin_paths.emplace_back(value());
    else if (name == "seed") args.seed = value();
    else if (name == "out") args.out = value();
    else if (name == "threads") args.threads = value();
    else if (name == "describe") args.describe = value();
    else if (name == "model") args.model = value();
    else if (name == "resume") args.resume = value();
    else if (name == "grid") args.grids.push_back(value());
    else if (name == "episodes") args.episodes = value();
    else if (name == "seeds") args.seeds = value();
    else if (name == "jobs") args.jobs = value();
    else if (name == "backend") args.backend = value();
    else if (name == "tau") args.taus.push_back(value());
    else if (name == "reps") args.reps = value();
    else if (name == "score") args.score = value();
  }
  return args;
}

std::int64_t parse_count(const std::string& option, const std::string& text, std::int64_t min) {
  std::size_t used = 0;
  long long v = 0;
  try {
    v = std::stoll(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || text.empty() || v < min)
    throw BadInput(option + " must be an integer >= " + std::to_string(min) + ", got '" + text + "'");
  return v;
}

// Config, overrides and plugins: everything `validate` and `run` share.
Setup load(const std::string& command, const Args& args) {
  if (args.positional.size() != 1)
    throw BadInput("engine " + command + ": expected one CONFIG file; see engine " + command + " --help");
  Overrides overrides{args.sets, std::nullopt};
  if (args.seed) overrides.seed = parse_count("--seed", *args.seed, 0);
  return load_setup(args.positional[0], overrides, args.plugin_paths);
}

std::unique_ptr<Trainer> build_trainer(Plan plan, int threads) {
  const Plan located = plan;
  try {
    return std::make_unique<Trainer>(std::move(plan), threads);
  } catch (const ConfigError& e) {
    located.rethrow_located(e);
  }
}

int cmd_resume(const Args& args, int threads) {
  if (!args.positional.empty() || !args.sets.empty() || args.seed || args.out || args.overwrite)
    throw BadInput("engine run --resume RUN_DIR takes no CONFIG, --set, --seed, --out or --overwrite: the run's "
                     "own config.toml is used");
  const fs::path run_dir = *args.resume;
  if (fs::exists(run_dir / "summary.json")) throw BadInput("run directory " + run_dir.string() + " is already complete");
  if (!fs::exists(run_dir / "checkpoint.rle"))
    throw BadInput("run directory " + run_dir.string() + " has no checkpoint to resume from");
  Args from_run = args;
  from_run.positional = {(run_dir / "config.toml").string()};
  auto [registry, plan] = load("run", from_run);
  auto trainer = build_trainer(std::move(plan), threads);
  trainer->run(run_dir, /*resume=*/true);
  return 0;
}

int cmd_run(const Args& args) {
  const int threads = args.threads ? static_cast<int>(parse_count("--threads", *args.threads, 1)) : 1;
  configure_torch(threads);
  if (args.resume) return cmd_resume(args, threads);
  auto [registry, plan] = load("run", args);
  const fs::path run_dir = fs::path(args.out.value_or("runs")) / plan.name() / ("seed_" + std::to_string(plan.seed()));
  auto trainer = build_trainer(std::move(plan), threads);
  std::error_code ec;
  if (fs::exists(run_dir, ec) && !fs::is_empty(run_dir, ec)) {
    if (!args.overwrite)
      throw BadInput("run directory " + run_dir.string() + " already exists (use --overwrite or another --out)");
    fs::remove_all(run_dir);
  }
  fs::create_directories(run_dir, ec);
  if (ec) throw BadInput(run_dir.string() + ": cannot create run directory: " + ec.message());
  trainer->run(run_dir, /*resume=*/false);
  return 0;
}

int cmd_validate(const Args& args) {
  configure_torch(1);
  auto [registry, plan] = load("validate", args);
  const std::string summary =
      fmt::format("{}: ok: env {}, network {}, replay {}, explorer {}; {} steps, seed {}", args.positional[0],
                  plan.env.component->name, plan.network.component->name, plan.replay.component->name,
                  plan.explorer.component->name, plan.experiment.get_int("total_timesteps"), plan.seed());
  const Plan copy = plan;
  auto trainer = build_trainer(std::move(plan), 1);
  // The status goes to stderr, so that `validate --print > FILE` writes a config that runs as is.
  if (args.print) std::cout << copy.to_toml(trainer->max_episode_steps());
  std::cerr << summary << "\n";
  return 0;
}

// The network of a run directory, built from its resolved config.
std::shared_ptr<QNetwork> run_network(const fs::path& run_dir, const Args& args) {
  return make_network(load_run_setup(run_dir, args.plugin_paths).plan);
}

int cmd_export(const Args& args) {
  if (args.positional.size() != 1) throw BadInput("engine export: expected one RUN_DIR; see engine export --help");
  configure_torch(1);
  const fs::path run_dir = args.positional[0];
  auto network = run_network(run_dir, args);
  load_model(*network, run_dir / ("model_" + args.model.value_or("final") + ".pt"));
  const std::string json = state_dict_json(*network);
  if (args.out) write_file_atomic(*args.out, json);
  else std::cout << json;
  return 0;
}

int cmd_import(const Args& args) {
  if (args.positional.size() != 2)
    throw BadInput("engine import: expected RUN_DIR and STATE_DICT.json; see engine import --help");
  configure_torch(1);
  const fs::path run_dir = args.positional[0], source = args.positional[1];
  const fs::path target = run_dir / ("model_" + args.model.value_or("imported") + ".pt");
  if (fs::exists(target) && !args.overwrite)
    throw BadInput(target.string() + " already exists (use --overwrite or another --model)");
  auto network = run_network(run_dir, args);
  std::ifstream in(source, std::ios::binary);
  if (!in) throw BadInput(source.string() + ": cannot read");
  const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  const Json document = parse_json(text, source.string());
  if (!document.is_object()) throw BadInput(source.string() + ": expected a JSON object");
  const auto it = document.find("state_dict");
  load_state_dict(*network, it != document.end() ? *it : document, source.string());
  save_model(*network, target);
  std::cout << target.string() << "\n";
  return 0;
}

int cmd_sweep(const Args& args) {
  SweepOptions options;
  for (const auto& c : args.positional) options.configs.emplace_back(c);
  options.sets = args.sets, options.grids = args.grids, options.plugin_paths = args.plugin_paths;
  options.seeds = args.seeds.value_or("");
  options.jobs = args.jobs ? static_cast<int>(parse_count("--jobs", *args.jobs, 1)) : 1;
  options.backend = args.backend.value_or("local");
  options.out = args.out.value_or("runs");
  return sweep(options);
}

int cmd_eval(const Args& args) {
  if (args.positional.size() != 1) throw BadInput("engine eval: expected one RUN_DIR; see engine eval --help");
  configure_torch(1);
  const std::string model = args.model.value_or("best");
  const auto episodes = args.episodes ? parse_count("--episodes", *args.episodes, 1) : 20;
  std::optional<std::uint64_t> seed;
  if (args.seed) seed = static_cast<std::uint64_t>(parse_count("--seed", *args.seed, 0));
  const auto result = evaluate_run(args.positional[0], model, episodes, seed, args.plugin_paths);
  double sum = 0, best = -INFINITY;
  for (const auto& e : result.episodes) sum += e.episode_return, best = std::max(best, e.episode_return);
  std::cout << fmt::format("{} model_{}.pt on {}: {} greedy episodes, mean return {:.2f}, best {:.2f} -> {}\n",
                           args.positional[0], model, result.env_id, result.episodes.size(), sum / result.episodes.size(),
                           best, (fs::path(args.positional[0]) / ("eval_" + model + ".csv")).string());
  return 0;
}

int cmd_table(const Args& args) {
  if (args.positional.size() != 1) throw BadInput("engine table: expected one SWEEP_DIR; see engine table --help");
  configure_torch(1);
  print_table(args.positional[0], args.episodes ? parse_count("--episodes", *args.episodes, 1) : 20, args.plugin_paths);
  return 0;
}

int cmd_report(const Args& args) {
  ReportOptions options;
  for (const auto& p : args.positional) options.inputs.emplace_back(p);
  for (const auto& t : args.taus) {
    const auto eq = t.find('=');
    if (eq == std::string::npos || eq == 0) throw BadInput("--tau " + t + ": expected ENV=T, e.g. CartPole-v1=500");
    try {
      std::size_t used = 0;
      options.tau[t.substr(0, eq)] = std::stod(t.substr(eq + 1), &used);
      if (used != t.size() - eq - 1) throw std::invalid_argument("trailing");
    } catch (const std::exception&) {
      throw BadInput("--tau " + t + ": T must be a number");
    }
  }
  if (args.reps) options.reps = static_cast<std::size_t>(parse_count("--reps", *args.reps, 1));
  if (args.seed) options.seed = static_cast<std::uint64_t>(parse_count("--seed", *args.seed, 0));
  options.score = args.score.value_or("final");
  if (options.score != "final" && options.score != "best") throw BadInput("--score must be final or best");
  options.out = args.out.value_or("report");
  options.plugin_paths = args.plugin_paths;
  if (options.score == "best") configure_torch(1);
  report(options);
  return 0;
}

int cmd_plugins(const Args& args) {
  if (!args.positional.empty()) throw BadInput("engine plugins: unexpected argument '" + args.positional[0] + "'");
  Registry registry(plugin_search_path(args.plugin_paths, {}));
  if (args.describe) {
    auto found = registry.find_any_kind(*args.describe);
    if (found.empty()) {
      std::vector<std::string> names;
      for (const auto& c : registry.components()) names.push_back(c.name);
      throw PluginError("unknown plugin '" + *args.describe + "'" + did_you_mean(*args.describe, names));
    }
    for (const Component* c : found) {
      std::cout << fmt::format("{} plugin '{}' {}: {}\n  file: {} (plugin {} {})\n", kind_name(c->kind), c->name,
                               c->version, c->description, c->file.string(), c->plugin, c->plugin_version);
      const Keys keys = c->factory->keys();
      std::cout << (keys.empty() ? "  keys: none\n" : "  keys:\n");
      for (const auto& k : keys) {
        const std::string constraint = k.constraint();
        std::cout << fmt::format("    {} = {}\n        {}{}\n", k.name(), to_toml(k.default_value()), k.doc(),
                                 constraint.empty() ? "" : " (" + constraint + ")");
      }
    }
    return 0;
  }
  std::cout << fmt::format("{:<12} {:<16} {:<9} {}\n", "KIND", "NAME", "VERSION", "FILE");
  for (const auto& c : registry.components())
    std::cout << fmt::format("{:<12} {:<16} {:<9} {}\n", kind_name(c.kind), c.name, c.version, c.file.string());
  if (!registry.rejected().empty()) {
    std::cout << "\nrejected:\n";
    for (const auto& r : registry.rejected()) std::cout << "  " << r.file.string() << ": " << r.reason << "\n";
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  select_blas_kernels(argv);
  // A first SIGINT/SIGTERM asks the trainer to checkpoint and stop; a second one ends it at once.
  for (int signal : {SIGINT, SIGTERM}) {
    struct sigaction action {};
    action.sa_handler = [](int s) { request_stop(s); };
    action.sa_flags = SA_RESETHAND;
    sigemptyset(&action.sa_mask);
    sigaction(signal, &action, nullptr);
  }
  const std::string command = argc > 1 ? argv[1] : "";
  try {
    if (command.empty() || command == "--help" || command == "-h" || command == "help") {
      std::cout << kMainHelp;
      return command.empty() ? 2 : 0;  // no command at all is a bad command line
    }
    if (command == "--version") {
      std::cout << "rle " RLE_SDK_VERSION " (plugin ABI " << RLE_ABI_VERSION << ", " RLE_BUILD_FINGERPRINT ")\n"
                << "BLAS: " << blas_description() << "\n";
      return 0;
    }
    struct Command {
      const char* name;
      const char* help;
      std::vector<std::string> options;
      int (*run)(const Args&);
    };
    const Command commands[] = {
        {"run", kRunHelp, {"set", "seed", "out", "overwrite", "resume", "threads", "plugin-path"}, cmd_run},
        {"validate", kValidateHelp, {"set", "seed", "print", "plugin-path"}, cmd_validate},
        {"plugins", kPluginsHelp, {"describe", "plugin-path"}, cmd_plugins},
        {"sweep", kSweepHelp, {"seeds", "grid", "set", "jobs", "backend", "out", "plugin-path"}, cmd_sweep},
        {"eval", kEvalHelp, {"model", "episodes", "seed", "plugin-path"}, cmd_eval},
        {"table", kTableHelp, {"episodes", "plugin-path"}, cmd_table},
        {"report", kReportHelp, {"tau", "reps", "seed", "score", "out", "plugin-path"}, cmd_report},
        {"export", kExportHelp, {"model", "out", "plugin-path"}, cmd_export},
        {"import", kImportHelp, {"model", "overwrite", "plugin-path"}, cmd_import},
    };
    for (const auto& c : commands) {
      if (command != c.name) continue;
      const Args args = parse_args(command, argc - 2, argv + 2, c.options);
      if (args.help) {
        std::cout << c.help;
        return 0;
      }
      return c.run(args);
    }
    throw BadInput("unknown command '" + command + "'" + did_you_mean(command, {"run", "validate", "plugins", "sweep", "eval", "table", "report", "export", "import"}) +
                     "; see engine --help");
  } catch (const std::exception& e) {
    // One line on stderr; the exit code says which kind of failure it was (errors.hpp).
    if (dynamic_cast<const Interrupted*>(&e)) std::cerr << "\n" << e.what() << "\n";
    else std::cerr << "error: " << e.what() << "\n";
    return exit_code(e);
  }
}
