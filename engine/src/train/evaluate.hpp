// Greedy evaluation: argmax-Q episodes of a trained network, as the paper's Table 2 played them.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace rle {
class QNetwork;
class Environment;
}  // namespace rle

namespace rle::engine {

struct EvalEpisode {
  double episode_return = 0;
  std::int64_t length = 0;
  std::vector<float> max_q;     // max_a Q(s_t, a) at each step
  std::vector<double> rewards;  // the reward of each step
};

// What watches greedy episodes as they are played (render/recorder.hpp writes their frames).
class EvalObserver {
 public:
  virtual ~EvalObserver() = default;
  // Before the first episode; may refuse the environment (BadInput naming `env_plugin`).
  virtual void begin(const Environment& env, const std::string& env_plugin) = 0;
  // After each reset (step 0) and after each step of episode `episode` (from 0).
  virtual void observe(const Environment& env, std::int64_t episode, std::int64_t step) = 0;
  // After the last episode.
  virtual void end() = 0;
};

// The plugins an evaluation calls, for its errors.
struct EvalPlugins {
  std::string environment, network;
};

// What an evaluation plays: `episodes` episodes of at most `max_episode_steps` steps, the first
// reset with `seed` and the others continuing the environment's stream.
struct EvalOptions {
  std::int64_t episodes = 1;
  std::uint64_t seed = 0;
  std::int64_t max_episode_steps = 0;
  bool fast_act = true;  // the network's batch-1 fast path (QNetwork::act) where it has one
  EvalObserver* observer = nullptr;
};

// The network runs in eval mode, without parameter noise. RunFailure naming the plugin if one
// breaks its contract.
std::vector<EvalEpisode> evaluate_greedy(QNetwork& network, Environment& env, const EvalPlugins& plugins,
                                         const EvalOptions& options);

// The default evaluation seed of a run: an engine stream of its seed, apart from training's.
std::uint64_t eval_seed(std::uint64_t run_seed);
// The first reset's seed of evaluation k (from 0) during training: a stream of its own.
std::uint64_t training_eval_seed(std::uint64_t run_seed, std::int64_t k);

// eval.csv, eval_MODEL.csv (io/run_files.hpp)
void write_eval_csv(const std::filesystem::path& path, const std::vector<EvalEpisode>& episodes);
// eval_MODEL_trace.csv: the paper's Q-value-over-episode and Q-value-vs-reward figures.
void write_trace_csv(const std::filesystem::path& path, const std::vector<EvalEpisode>& episodes);

}  // namespace rle::engine
