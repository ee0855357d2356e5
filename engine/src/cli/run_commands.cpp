// engine run, engine validate: one config, one run.
#include <filesystem>
#include <iostream>
#include <memory>

#include <fmt/format.h>

#include "cli/commands.hpp"
#include "contracts/components.hpp"
#include "errors.hpp"
#include "render/frame.hpp"
#include "rle/environment.hpp"
#include "runtime/threads.hpp"
#include "setup/boundary.hpp"
#include "setup/load.hpp"
#include "train/run_directory.hpp"

namespace fs = std::filesystem;

namespace rle::engine::cli {
namespace {

constexpr const char* kRunsDir = "runs";

// CONFIG with its overrides and plugins: what run and validate read.
struct ConfigInput {
  std::vector<std::string> config;  // one CONFIG file
  std::vector<std::string> sets;
  std::optional<std::int64_t> seed;
  std::vector<fs::path> plugin_paths;

  Setup load(const std::string& command) const {
    if (config.size() != 1)
      throw BadInput("engine " + command + ": expected one CONFIG file; see engine " + command + " --help");
    return load_setup(config[0], {sets, seed}, plugin_paths);
  }
};

void add_config_input(CLI::App& command, ConfigInput& input) {
  add_positionals(command, input.config, "CONFIG");
  add_sets(command, input.sets);
  add_count(command, "--seed", input.seed, 0, "N", "override experiment.seed");
}

struct RunOptions {
  ConfigInput input;
  std::optional<std::string> out;
  bool overwrite = false;
  std::optional<std::string> resume;
  int threads = 1;
};

int resume(const RunOptions& o) {
  if (!o.input.config.empty() || !o.input.sets.empty() || o.input.seed || o.out || o.overwrite)
    throw BadInput(
        "engine run --resume RUN_DIR takes no CONFIG, --set, --seed, --out or --overwrite: the run's "
        "own config.toml is used");
  resume_run(*o.resume, o.input.plugin_paths, o.threads);
  return 0;
}

int run(const RunOptions& o) {
  configure_torch(o.threads);
  if (o.resume) return resume(o);
  auto [registry, plan] = o.input.load("run");
  train_new_run(std::move(plan), o.out.value_or(kRunsDir), o.overwrite, o.threads);
  return 0;
}

struct ValidateOptions {
  ConfigInput input;
  bool print = false;
};

int validate(const ValidateOptions& o) {
  configure_torch(1);
  auto [registry, plan] = o.input.load("validate");
  const std::string status =
      fmt::format("{}: ok: env {}, network {}, replay {}, explorer {}; {} steps, seed {}", o.input.config[0],
                  plan.env.component->name, plan.network.component->name, plan.replay.component->name,
                  plan.explorer.component->name, plan.experiment_config().total_timesteps, plan.seed());
  const Plan copy = plan;
  auto trainer = build_trainer(std::move(plan), 1);
  // The status goes to stderr, so that `validate --print > FILE` writes a config that runs as is.
  if (o.print) std::cout << copy.to_toml(trainer->max_episode_steps());
  std::cerr << status << "\n";
  return 0;
}

struct RenderOptions {
  ConfigInput input;  // input.config: CONFIG or RUN_DIR
  std::string out;
};

// The environment of a config or a run after its reset with the seed, drawn as a PNG file.
int render(const RenderOptions& o) {
  const ConfigInput& in = o.input;
  const bool run_dir = in.config.size() == 1 && fs::is_directory(in.config[0]);
  if (run_dir && !in.sets.empty()) throw BadInput("engine render: --set applies to a CONFIG, not to a RUN_DIR");
  const Setup setup = run_dir ? load_run_setup(in.config[0], in.plugin_paths) : in.load("render");
  const Plan& plan = setup.plan;
  auto env = make_environment(plan);
  if (!renders(env->spec()))
    throw BadInput("environment plugin '" + plan.env.component->name + "' (" + env->spec().id + ") does not render");
  const std::uint64_t seed = in.seed ? static_cast<std::uint64_t>(*in.seed) : plan.seed();
  const std::string& name = plan.env.component->name;
  plugin_call({Kind::environment, name, "reset()"}, [&] { return env->reset(seed); });
  write_png(plugin_call({Kind::environment, name, "render()"}, [&] { return render_frame(*env); }), o.out);
  std::cout << fmt::format("{} after reset(seed={}) -> {}\n", env->spec().id, seed, o.out);
  return 0;
}

}  // namespace

void add_run_commands(CommandLine& cli) {
  auto r = std::make_shared<RunOptions>();
  CLI::App& run_command =
      cli.add("run", "train one run and write its run directory",
              R"(Trains one run of CONFIG and writes OUT/NAME/seed_SEED/: config.toml (resolved), episodes.csv,
updates.csv, eval.csv, summary.json, model_best.pt, model_final.pt, and while it runs
checkpoint.rle. SIGINT or SIGTERM writes a checkpoint and exits with 130 or 143; with
--resume RUN_DIR instead of CONFIG (and only --threads and --plugin-path besides), it continues
such a run (or one killed after a periodic checkpoint) exactly where it stood.)",
              r, run);
  add_config_input(run_command, r->input);
  run_command.add_option("--out", r->out, "parent of the run directories")->type_name("DIR")->default_str(kRunsDir);
  run_command.add_flag("--overwrite", r->overwrite, "replace an existing run directory");
  run_command
      .add_option("--resume", r->resume, "continue the interrupted run in RUN_DIR (its config.toml and checkpoint)")
      ->type_name("RUN_DIR");
  add_count(run_command, "--threads", r->threads, 1, "N", "intra-op threads (run seeds in parallel processes instead)");
  add_plugin_path(run_command, r->input.plugin_paths);

  auto v = std::make_shared<ValidateOptions>();
  CLI::App& validate_command =
      cli.add("validate", "check a config and the plugins it names, write nothing",
              R"(Loads CONFIG (following `extends`), applies overrides, finds every plugin it names, checks every
key against what the engine and the plugins declare, and builds the components. Writes nothing;
the status line goes to stderr.)",
              v, validate);
  add_config_input(validate_command, v->input);
  validate_command.add_flag("--print", v->print, "print the resolved config on stdout");
  add_plugin_path(validate_command, v->input.plugin_paths);

  auto d = std::make_shared<RenderOptions>();
  CLI::App& render_command =
      cli.add("render", "draw an environment's reset state as a PNG file",
              R"(Builds the environment of CONFIG (or of the run in RUN_DIR), resets it with the seed (--seed, or
the config's experiment.seed) and writes what it draws, at its native size, to FILE.png: the
paper's Fig. 5. The environment must render.)",
              d, render);
  add_config_input(render_command, d->input);
  render_command.add_option("--out", d->out, "the PNG file to write")->type_name("FILE.png")->required();
  add_plugin_path(render_command, d->input.plugin_paths);
}

}  // namespace rle::engine::cli
