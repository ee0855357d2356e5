#include "experiments/batch_dependence.hpp"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>

#include "contracts/components.hpp"
#include "io/run_files.hpp"
#include "rle/environment.hpp"
#include "rle/explorer.hpp"
#include "rle/network.hpp"
#include "rle/random.hpp"
#include "setup/config.hpp"
#include "setup/load.hpp"
#include "train/model_io.hpp"

namespace fs = std::filesystem;

namespace rle::engine {
namespace {

// Q-values of every row of `states` [n, obs] in minibatches of `batch` rows.
torch::Tensor q_values(QNetwork& network, const torch::Tensor& states, std::int64_t batch) {
  std::vector<torch::Tensor> rows;
  for (std::int64_t first = 0; first < states.size(0); first += batch)
    rows.push_back(network.forward(states.narrow(0, first, std::min(batch, states.size(0) - first))));
  return torch::cat(rows);
}

}  // namespace

BatchDependence measure_batch_dependence(const fs::path& run_dir, std::int64_t minibatches,
                                         const std::vector<fs::path>& plugin_paths) {
  const RunFiles files(run_dir);
  const auto [registry, plan] = load_run_setup(run_dir, plugin_paths);
  auto env = make_environment(plan);
  const EnvSpec spec = env->spec();
  auto network = make_network(plan, spec);
  load_model(*network, files.model("final"));
  const auto experiment = plan.experiment_config();
  const auto agent = plan.agent_config();
  const std::int64_t batch = agent.batch_size, n = minibatches * batch, obs = spec.observation.size();
  auto explorer = make_explorer(plan, ExplorerContext{experiment.total_timesteps, spec.action.n});

  // The states: the final model's policy with the exploration of the end of training, from a reset
  // of a stream of its own, each episode cut at the run's time limit.
  Generator stream(SeedSequence(plan.seed(), {6}));
  torch::NoGradGuard no_grad;
  network->eval();
  auto states = torch::empty({n, obs});
  float* row = states.data_ptr<float>();
  const std::int64_t limit = plan.time_limit(spec);
  auto observation = env->reset(SeedSequence(plan.seed(), {7}).generate_state32(1)[0]);
  std::vector<float> q(static_cast<std::size_t>(spec.action.n));
  for (std::int64_t i = 0, length = 0; i < n; ++i) {
    std::copy(observation.begin(), observation.end(), row + i * obs);
    const auto one = states.narrow(0, i, 1);
    const QValues q_of_state = [&]() -> std::span<const float> {
      const auto out = network->forward(one).contiguous();
      std::copy(out.data_ptr<float>(), out.data_ptr<float>() + spec.action.n, q.begin());
      return q;
    };
    const std::int64_t action = explorer->act(q_of_state, experiment.total_timesteps, stream);
    const Step step = env->step(action);
    observation = step.observation;
    if (step.terminated || ++length >= limit) {
      observation = env->reset(std::nullopt);
      length = 0;
    }
  }
  // Alone, and in minibatches of the shuffled states.
  const auto alone = q_values(*network, states, 1);
  std::vector<std::int64_t> order(static_cast<std::size_t>(n));
  for (std::int64_t i = 0; i < n; ++i) order[static_cast<std::size_t>(i)] = i;
  for (std::int64_t i = n - 1; i > 0; --i)  // Fisher-Yates from the run's own stream
    std::swap(order[static_cast<std::size_t>(i)], order[stream.below(static_cast<std::uint64_t>(i + 1))]);
  const auto index = torch::tensor(order, torch::kInt64);
  const auto in_batches =
      torch::empty_like(alone).index_copy_(0, index, q_values(*network, states.index({index}), batch));

  const Summary summary = read_summary(files.summary());
  BatchDependence out{summary.env, summary.experiment_label(), plan.seed(), n, batch};
  out.mean_abs_difference = (alone - in_batches).abs().mean().item<double>();
  out.mean_abs_q = alone.abs().mean().item<double>();
  out.action_disagreement = (alone.argmax(1) != in_batches.argmax(1)).to(torch::kFloat64).mean().item<double>();
  return out;
}

}  // namespace rle::engine
