// How a LunarLander plugin's physics behaves, as CSV rows, for docs/reproduction.md:
//   replay:   Gymnasium's reference episodes (recorded on Box2D 2.3) replayed action for action:
//             how many leading steps are bit-identical, the largest observation difference before
//             the first contact, and when and how each episode ends, the reference's and ours;
//   policies: uniform random actions and Gymnasium's heuristic controller, N seeded episodes each:
//             return, length, first leg contact and how the episode ends.
// An episode ends "rest" (the lander asleep: +100), "crash" (the body touches: -100), "outside"
// (|x| >= 1: -100), "limit" (the time limit) or, in a replay, "open" (not ended when the
// reference's rows stop). Figures only; tools/reproduce runs it, integration_lunar_physics tests it.
#include <fmt/format.h>
#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "../../plugins/env/lunar_lander/heuristic.hpp"
#include "contracts/checked_environment.hpp"
#include "contracts/components.hpp"
#include "contracts/validate.hpp"
#include "errors.hpp"
#include "io/csv.hpp"
#include "io/files.hpp"
#include "rle/environment.hpp"
#include "rle/random.hpp"
#include "setup/boundary.hpp"
#include "setup/registry.hpp"

using Csv = rle::engine::CsvTable;

namespace {

struct Options {
  std::string env = "lunar_lander";
  std::vector<std::filesystem::path> plugin_paths;
  std::filesystem::path out;
};

using namespace rle::engine;

// The environment plugin, called through the engine's boundary and held to its checks, as a run
// would: whatever it throws or returns wrong ends the tool with one line naming it.
class Lander {
 public:
  Lander(const Options& options, const Registry& registry) : env_(build(options.env, registry), options.env) {
    const auto& spec = env_.spec();
    if (spec.observation.size() != 8 || spec.action.n != 4)
      refuse(fmt::format("is no LunarLander: {} observations and {} actions, not 8 and 4", spec.observation.size(),
                         spec.action.n),
             {Kind::environment, env_.name(), "", Stage::build});
  }
  std::span<const float> reset(std::optional<std::uint64_t> seed) { return env_.reset(seed); }
  rle::Step step(std::int64_t action, std::int64_t t) { return env_.step(action, t); }

 private:
  static std::unique_ptr<rle::Environment> build(const std::string& name, const Registry& registry) {
    const auto& component = registry.find(Kind::environment, name);
    const PluginCall call{Kind::environment, name, "", Stage::build};
    auto env = plugin_call(call, [&] {
      return factory<rle::EnvironmentFactory>(component).make(rle::ConfigView("env", keys_of(component), {}));
    });
    if (!env) refuse("failed to build: its factory returned nothing", call);
    require(spec_violation(plugin_call(call, [&]() -> const rle::EnvSpec& { return env->spec(); })), call);
    return env;
  }

  CheckedEnvironment env_;
};

bool contact(std::span<const float> obs) { return obs[6] != 0 || obs[7] != 0; }

// How a step that ended an episode ended, from its reward and observation (Gymnasium's rewards:
// -100 for a crash or leaving the screen, +100 for coming to rest, which overrides).
std::string ending(double reward, std::span<const float> obs) {
  if (reward == 100) return "rest";
  return std::abs(obs[0]) >= 1 ? "outside" : "crash";
}

// One episode as the rows of a reference file give it: their actions, observations and flags.
struct Reference {
  std::string source, id;
  std::optional<std::uint64_t> reset_seed;  // nullopt: reset() continues the generator
  std::vector<std::int64_t> actions;        // actions[t] for t >= 1
  std::vector<std::vector<float>> obs;      // obs[t]
  std::vector<double> rewards;
  std::vector<bool> terminated, truncated;
};

std::vector<float> observation(const Csv& csv, std::size_t row) {
  std::vector<float> obs(8);
  for (int i = 0; i < 8; ++i) obs[i] = static_cast<float>(csv.number(row, "obs_" + std::to_string(i)));
  return obs;
}

// The episodes of `csv`, each from its t = 0 row; `reset_seed(first_row)` says how it was reset.
template <class ResetSeed, class Id>
std::vector<Reference> episodes(const Csv& csv, const std::string& source, ResetSeed reset_seed, Id id) {
  std::vector<Reference> out;
  for (std::size_t row = 0; row < csv.size(); ++row) {
    if (csv.integer(row, "t") == 0) {
      out.push_back({source, id(row), reset_seed(row), {-1}, {observation(csv, row)}, {0}, {false}, {false}});
      continue;
    }
    if (out.empty() || csv.integer(row, "t") != static_cast<long long>(out.back().obs.size()))
      throw std::runtime_error("row " + std::to_string(row + 2) + " does not continue an episode");
    auto& e = out.back();
    e.actions.push_back(csv.integer(row, "action"));
    e.obs.push_back(observation(csv, row));
    e.rewards.push_back(csv.number(row, "reward"));
    e.terminated.push_back(csv.integer(row, "terminated") == 1);
    e.truncated.push_back(csv.integer(row, "truncated") == 1);
  }
  return out;
}

// `read` of one reference file; a file that does not parse is bad input naming it.
template <class Read>
auto read_reference(const std::filesystem::path& file, Read read) {
  try {
    return read(Csv(file.string()));
  } catch (const std::exception& e) {
    throw BadInput(file.string() + " is no LunarLander reference file: " + e.what());
  }
}

// Gymnasium's reference episodes: the cases (reset with their reset_seed) and the seeded episodes
// (episode 0 reset with its seed, episode 1 continuing the generator).
std::vector<Reference> reference_episodes(const std::filesystem::path& folder) {
  const auto seeds = read_reference(folder / "lunarlander_cases.csv", [](const Csv& cases) {
    std::map<std::string, std::uint64_t> seeds;
    for (std::size_t c = 0; c < cases.size(); ++c)
      seeds[cases.at(c, "case_id")] = cases.unsigned_integer(c, "reset_seed");
    return seeds;
  });
  auto all = read_reference(folder / "lunarlander_trajectories.csv", [&](const Csv& steps) {
    return episodes(
        steps, "trajectories",
        [&](std::size_t row) -> std::optional<std::uint64_t> { return seeds.at(steps.at(row, "case_id")); },
        [&](std::size_t row) { return steps.at(row, "case_id"); });
  });
  const auto seeded = read_reference(folder / "lunarlander_seeded.csv", [](const Csv& csv) {
    return episodes(
        csv, "seeded",
        [&](std::size_t row) -> std::optional<std::uint64_t> {
          if (csv.integer(row, "episode") != 0) return std::nullopt;
          return csv.unsigned_integer(row, "seed");
        },
        [&](std::size_t row) { return csv.at(row, "seed") + ":" + csv.at(row, "episode"); });
  });
  all.insert(all.end(), seeded.begin(), seeded.end());
  return all;
}

std::string reference_ending(const Reference& e) {
  const auto last = e.obs.size() - 1;
  if (e.terminated[last]) return ending(e.rewards[last], e.obs[last]);
  return e.truncated[last] ? "limit" : "open";
}

std::string first_contact(const std::vector<std::vector<float>>& obs) {
  for (std::size_t t = 0; t < obs.size(); ++t)
    if (contact(obs[t])) return std::to_string(t);
  return "";
}

// A bad output path fails before any work; the file itself is written whole at the end
// (write_file_atomic), so a failed call leaves an earlier one as it was.
void check_output(const std::filesystem::path& path) {
  const std::filesystem::path folder = path.has_parent_path() ? path.parent_path() : ".";
  if (!std::filesystem::is_directory(folder))
    throw BadInput("cannot write " + path.string() + ": no folder " + folder.string());
}

int replay(const Options& options, const std::filesystem::path& reference) {
  for (const char* file : {"lunarlander_cases.csv", "lunarlander_trajectories.csv", "lunarlander_seeded.csv"})
    if (!std::filesystem::is_regular_file(reference / file))
      throw BadInput("no " + (reference / file).string() + " (the reference folder holds lunarlander_*.csv)");
  const auto all = reference_episodes(reference);
  const Registry registry(plugin_search_path(options.plugin_paths, {}));
  auto env = std::make_unique<Lander>(options, registry);
  check_output(options.out);
  std::string out =
      "physics,source,episode,reference_steps,reference_end,reference_first_contact,steps,end,first_contact,"
      "identical_rows,max_obs_diff_before_contact\n";
  for (const auto& e : all) {
    if (e.reset_seed) env = std::make_unique<Lander>(options, registry);
    const auto reset = env->reset(e.reset_seed);
    std::vector<std::vector<float>> obs{{reset.begin(), reset.end()}};
    std::size_t identical = obs[0] == e.obs[0] ? 1 : 0;
    bool same = identical == 1, touched = contact(e.obs[0]);
    double worst = 0;
    auto compare = [&](std::size_t t) {
      if (touched) return;
      for (int i = 0; i < 8; ++i) worst = std::max(worst, double(std::abs(obs[t][i] - e.obs[t][i])));
    };
    compare(0);
    std::optional<std::size_t> ended;
    std::string end = "open";
    // Every reference action is played, also after ours ended: each step draws from the
    // generator that the next reset() continues.
    for (std::size_t t = 1; t < e.obs.size(); ++t) {
      const auto s = env->step(e.actions[t], static_cast<std::int64_t>(t));
      obs.emplace_back(s.observation.begin(), s.observation.end());
      same = same && obs[t] == e.obs[t] && s.reward == e.rewards[t] && s.terminated == e.terminated[t];
      identical += same;
      touched = touched || contact(e.obs[t]);
      compare(t);
      if (!ended && (s.terminated || e.truncated[t])) {
        ended = t;
        end = s.terminated ? ending(s.reward, s.observation) : "limit";
      }
    }
    out += fmt::format("{},{},{},{},{},{},{},{},{},{},{:.9g}\n", options.env, e.source, e.id, e.obs.size() - 1,
                       reference_ending(e), first_contact(e.obs), ended ? std::to_string(*ended) : "", end,
                       first_contact(obs), identical, worst);
  }
  write_file_atomic(options.out, out);
  return 0;
}

int policies(const Options& options, std::uint64_t count, std::uint64_t seed, int limit) {
  const Registry registry(plugin_search_path(options.plugin_paths, {}));
  const Lander probe(options, registry);  // a plugin that cannot be used fails before the output exists
  check_output(options.out);
  std::string out = "physics,policy,seed,return,length,end,first_contact\n";
  for (const std::string policy : {"random", "heuristic"}) {
    Lander env(options, registry);
    rle::Generator rng(seed);  // the random policy's one stream across its episodes
    for (std::uint64_t episode = 0; episode < count; ++episode) {
      const auto reset = env.reset(seed + episode);
      std::vector<float> obs(reset.begin(), reset.end());
      double total = 0;
      int t = 0;
      std::string end = "limit", touched;
      while (t < limit) {
        const auto action =
            policy == "random" ? static_cast<std::int64_t>(rng.below(4)) : rle::lunar_lander::heuristic(obs);
        const auto s = env.step(action, ++t);
        total += s.reward;
        obs.assign(s.observation.begin(), s.observation.end());
        if (touched.empty() && contact(obs)) touched = std::to_string(t);
        if (s.terminated) {
          end = ending(s.reward, s.observation);
          break;
        }
      }
      out += fmt::format("{},{},{},{:.17g},{},{},{}\n", options.env, policy, seed + episode, total, t, end, touched);
    }
  }
  write_file_atomic(options.out, out);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("How a LunarLander plugin's physics behaves, as CSV rows (tools/lunar_physics)");
  app.require_subcommand(1);
  Options options;
  auto common = [&](CLI::App* command) {
    command->add_option("--env", options.env, "the environment plugin (default: lunar_lander)");
    command->add_option("--plugin-path", options.plugin_paths, "a plugin file or directory searched first");
    command->add_option("--out", options.out, "the CSV file to write")->required();
  };
  std::filesystem::path reference;
  auto* replay_command = app.add_subcommand("replay", "replay Gymnasium's reference episodes");
  replay_command->add_option("reference", reference, "the reference folder (lunarlander_*.csv)")->required();
  common(replay_command);
  std::uint64_t count = 1000, seed = 0;
  int limit = 1000;
  auto* policies_command = app.add_subcommand("policies", "random and heuristic episodes");
  policies_command->add_option("--episodes", count, "episodes per policy (reset seeds SEED, SEED+1, ...)");
  policies_command->add_option("--seed", seed, "the first reset seed and the random policy's seed");
  policies_command->add_option("--limit", limit, "the time limit (Gymnasium's default: 1000)")
      ->check(CLI::PositiveNumber);
  common(policies_command);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);
    std::fprintf(stderr, "lunar_physics: %s\n", e.what());
    return 2;
  }
  try {
    return replay_command->parsed() ? replay(options, reference) : policies(options, count, seed, limit);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lunar_physics: %s\n", e.what());
    return rle::engine::exit_code(e);
  }
}
