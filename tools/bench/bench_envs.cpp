// Steps per second of each environment plugin alone: uniformly random actions, resets included.
// Figures only; nothing here passes or fails.
#include <chrono>
#include <cstdio>

#include "rle/environment.hpp"
#include "setup/registry.hpp"

using namespace rle;
using namespace rle::engine;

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
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf("%-14s %12.0f steps/s  (%lld steps, %lld episodes)\n", component.name.c_str(), steps / seconds,
                static_cast<long long>(steps), static_cast<long long>(episodes));
  }
}
