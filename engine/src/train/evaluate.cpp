#include "train/evaluate.hpp"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>

#include "contracts/acting.hpp"
#include "contracts/checked_environment.hpp"
#include "contracts/validate.hpp"
#include "errors.hpp"
#include "io/files.hpp"
#include "io/run_files.hpp"
#include "rle/environment.hpp"
#include "rle/network.hpp"
#include "rle/random.hpp"
#include "setup/boundary.hpp"

namespace rle::engine {

std::vector<EvalEpisode> evaluate_greedy(QNetwork& network, Environment& env, const EvalPlugins& names,
                                         const EvalOptions& options) {
  // Plain copies, not a structured binding: the lambdas below capture them (clang 14 cannot).
  const std::int64_t episodes = options.episodes, max_episode_steps = options.max_episode_steps;
  const std::uint64_t seed = options.seed;
  const bool fast_act = options.fast_act;
  EvalObserver* const observer = options.observer;
  const std::string& env_name = names.environment;
  CheckedEnvironment checked(env, env_name, "in evaluation");
  const PluginCall act{Kind::network, names.network, "act() in evaluation"};
  const EnvSpec& spec = checked.spec();
  std::vector<EvalEpisode> results;
  std::vector<float> obs;
  ActingQValues q_values(spec.action.n);
  network.eval();
  plugin_call({Kind::network, names.network, "clear_noise()"}, [&] { network.clear_noise(); });  // the mean weights
  if (observer) observer->begin(env, env_name);
  for (std::int64_t e = 0; e < episodes; ++e) {
    const auto first = checked.reset(e == 0 ? std::optional<std::uint64_t>(seed) : std::nullopt);
    obs.assign(first.begin(), first.end());
    if (observer) observer->observe(env, e, 0);
    EvalEpisode& episode = results.emplace_back();
    while (true) {
      const auto values = plugin_call(act, [&] { return q_values(network, obs, fast_act); });
      require(q_values_violation(values, spec.action.n), act);
      const auto action = std::max_element(values.begin(), values.end()) - values.begin();
      episode.max_q.push_back(values[action]);
      const Step s = checked.step(action);
      episode.rewards.push_back(s.reward);
      episode.episode_return += s.reward;
      ++episode.length;
      obs.assign(s.observation.begin(), s.observation.end());
      if (observer) observer->observe(env, e, episode.length);
      if (s.terminated || episode.length >= max_episode_steps) break;
    }
  }
  if (observer) observer->end();
  return results;
}

std::uint64_t eval_seed(std::uint64_t run_seed) { return SeedSequence(run_seed, {4}).generate_state32(1)[0]; }

std::uint64_t training_eval_seed(std::uint64_t run_seed, std::int64_t k) {
  return SeedSequence(run_seed, {5, static_cast<std::uint32_t>(k)}).generate_state32(1)[0];
}

void write_eval_csv(const std::filesystem::path& path, const std::vector<EvalEpisode>& episodes) {
  std::vector<EvalEpisodeRow> rows;
  for (std::size_t i = 0; i < episodes.size(); ++i)
    rows.push_back({static_cast<std::int64_t>(i), episodes[i].episode_return, episodes[i].length});
  write_file_atomic(path, csv_text(rows));
}

void write_trace_csv(const std::filesystem::path& path, const std::vector<EvalEpisode>& episodes) {
  std::vector<TraceRow> rows;
  for (std::size_t i = 0; i < episodes.size(); ++i)
    for (std::size_t t = 0; t < episodes[i].rewards.size(); ++t)
      rows.push_back({static_cast<std::int64_t>(i), static_cast<std::int64_t>(t + 1), episodes[i].max_q[t],
                      episodes[i].rewards[t]});
  write_file_atomic(path, csv_text(rows));
}

}  // namespace rle::engine
