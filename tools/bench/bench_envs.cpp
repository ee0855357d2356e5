// Steps per second of each environment plugin alone: uniformly random actions, resets included;
// and what the engine's checks of plugin outputs (contracts/validate.hpp) cost a run: an
// observation and a reward every step, a batch every gradient step. Figures only; nothing here
// passes or fails.
#include <algorithm>
#include <chrono>
#include <cstdio>

#include "contracts/validate.hpp"
#include "rle/environment.hpp"
#include "setup/registry.hpp"

using namespace rle;
using namespace rle::engine;

namespace {

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// ns per step of the checks of one step's observation and reward, and us per gradient step of the
// check of a valid batch of 128, for `env`'s observation size.
void print_check_costs(Environment& env) {
  const auto size = env.spec().observation.size();
  const auto obs = env.reset(0);
  constexpr int kSteps = 1'000'000, kBatches = 20'000;
  int violations = 0;
  auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < kSteps; ++i)
    violations += observation_violation(obs, size).has_value() + reward_violation(i * 1e-3).has_value();
  const double per_step = seconds_since(start) / kSteps;
  Batch batch;
  batch.resize(128, size);
  std::fill(batch.discounts.begin(), batch.discounts.end(), 0.99f);
  std::fill(batch.weights.begin(), batch.weights.end(), 1.0f);
  start = std::chrono::steady_clock::now();
  for (int i = 0; i < kBatches; ++i)
    violations += batch_violation(batch, {128, size, env.spec().action.n, false}).has_value();
  const double per_batch = seconds_since(start) / kBatches;
  std::printf("%-14s checks: %.0f ns per step (observation, reward), %.2f us per batch of 128%s\n", "", per_step * 1e9,
              per_batch * 1e6, violations ? " (violations!)" : "");
}

}  // namespace

int main(int argc, char** argv) {
  const std::int64_t steps = argc > 1 ? std::stoll(argv[1]) : 1'000'000;
  Registry registry(plugin_search_path({}, {}));
  for (const auto& component : registry.components()) {
    if (component.kind != Kind::environment) continue;
    auto env = factory<EnvironmentFactory>(component).make(ConfigView("env", component.factory->keys(), {}));
    Generator rng(0);
    const auto n = static_cast<std::uint64_t>(env->spec().action.n);
    const auto limit = env->spec().max_episode_steps;
    env->reset(0);
    std::int64_t length = 0, episodes = 0;
    const auto start = std::chrono::steady_clock::now();
    for (std::int64_t t = 0; t < steps; ++t) {
      const auto s = env->step(static_cast<std::int64_t>(rng.below(n)));
      if (s.terminated || ++length >= limit) env->reset(std::nullopt), length = 0, ++episodes;
    }
    const double seconds = seconds_since(start);
    std::printf("%-14s %12.0f steps/s  (%lld steps, %lld episodes)\n", component.name.c_str(), steps / seconds,
                static_cast<long long>(steps), static_cast<long long>(episodes));
    print_check_costs(*env);
  }
}
