#include "train/evaluate.hpp"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "errors.hpp"
#include "io/files.hpp"
#include "rle/environment.hpp"
#include "rle/network.hpp"
#include "rle/random.hpp"
#include "train/acting.hpp"

namespace rle::engine {
namespace {

void check_observation(std::span<const float> obs, std::int64_t expected, const std::string& env_name, std::int64_t t) {
  if (static_cast<std::int64_t>(obs.size()) != expected)
    throw RunFailure(
        fmt::format("evaluation step {}: environment plugin '{}' returned {} observation values, its spec says {}", t,
                    env_name, obs.size(), expected));
  for (float x : obs)
    if (!std::isfinite(x))
      throw RunFailure(
          fmt::format("evaluation step {}: environment plugin '{}' returned a non-finite observation", t, env_name));
}

}  // namespace

std::vector<EvalEpisode> evaluate_greedy(QNetwork& network, Environment& env, const std::string& env_name,
                                         std::int64_t episodes, std::uint64_t seed, std::int64_t max_episode_steps,
                                         bool fast_act, EvalObserver* observer) {
  const auto obs_size = env.spec().observation.size();
  std::vector<EvalEpisode> results;
  std::vector<float> obs;
  ActingQValues q_values(env.spec().action.n);
  network.eval();
  network.clear_noise();  // greedy with the mean weights
  if (observer) observer->begin(env, env_name);
  for (std::int64_t e = 0; e < episodes; ++e) {
    auto first = env.reset(e == 0 ? std::optional<std::uint64_t>(seed) : std::nullopt);
    check_observation(first, obs_size, env_name, 0);
    obs.assign(first.begin(), first.end());
    if (observer) observer->observe(env, e, 0);
    EvalEpisode& episode = results.emplace_back();
    while (true) {
      const auto values = q_values(network, obs, fast_act);
      const auto action = std::max_element(values.begin(), values.end()) - values.begin();
      episode.max_q.push_back(values[action]);
      const Step s = env.step(action);
      check_observation(s.observation, obs_size, env_name, episode.length + 1);
      episode.rewards.push_back(s.reward);
      episode.episode_return += s.reward, ++episode.length;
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
  std::string out = "episode,return,length\n";
  for (std::size_t i = 0; i < episodes.size(); ++i)
    out += fmt::format("{},{},{}\n", i, episodes[i].episode_return, episodes[i].length);
  write_file_atomic(path, out);
}

void write_trace_csv(const std::filesystem::path& path, const std::vector<EvalEpisode>& episodes) {
  std::string out = "episode,t,max_q,reward\n";
  for (std::size_t i = 0; i < episodes.size(); ++i)
    for (std::size_t t = 0; t < episodes[i].rewards.size(); ++t)
      out += fmt::format("{},{},{},{}\n", i, t + 1, episodes[i].max_q[t], episodes[i].rewards[t]);
  write_file_atomic(path, out);
}

}  // namespace rle::engine
