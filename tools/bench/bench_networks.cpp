// Acting latency (one greedy action: batch-1 forward in eval mode, no autograd) and update
// latency (one full gradient step at the paper's batch size: target-network forward, online
// forward and backward, gradient clipping, Adam: the engine's) of each network plugin, on
// Acrobot's sizes.
// Median and range over repeats. Figures only.
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cstdio>

#include <fmt/format.h>

#include "adam.hpp"
#include "registry.hpp"
#include "rle/network.hpp"
#include "trainer.hpp"

using namespace rle;
using namespace rle::engine;

namespace {

struct Figure {
  double median, low, high;  // microseconds per call
};

template <class F>
Figure microseconds_per_call(int repeats, int calls, F f) {
  f();  // warm-up
  std::vector<double> per_call;
  for (int r = 0; r < repeats; ++r) {
    const auto start = std::chrono::steady_clock::now();
    for (int i = 0; i < calls; ++i) f();
    per_call.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count() / calls);
  }
  std::sort(per_call.begin(), per_call.end());
  return {per_call[per_call.size() / 2], per_call.front(), per_call.back()};
}

}  // namespace

int main() {
  configure_torch(1);
  Registry registry(plugin_search_path({}, {}));
  std::printf("%-8s %28s %28s %34s\n", "network", "act, forward() (us)", "act, fast path (us)", "update, batch 128 (us)");
  for (const auto& component : registry.components()) {
    if (component.kind != Kind::network) continue;
    const auto& make = factory<NetworkFactory>(component);
    const ConfigView config("network", component.factory->keys(), {});
    auto online = make.make(config, NetworkContext{6, 3}), target = make.make(config, NetworkContext{6, 3});
    Adam adam(online->parameters(), 6.3e-4, 1e-8);
    const auto one = torch::randn({1, 6}), obs = torch::randn({128, 6}), next = torch::randn({128, 6});
    const auto actions = torch::randint(3, {128, 1}, torch::kInt64);
    online->eval();
    const Figure act = microseconds_per_call(5, 2000, [&] {
      c10::InferenceMode guard;
      online->forward(one).argmax(1);
    });
    std::vector<float> q(3);
    const bool has_fast = online->act({one.data_ptr<float>(), 6}, q);
    const Figure fast = microseconds_per_call(5, 20000, [&] { online->act({one.data_ptr<float>(), 6}, q); });
    target->eval();
    const Figure update = microseconds_per_call(5, 100, [&] {
      torch::Tensor y;
      {
        torch::NoGradGuard no_grad;
        y = 0.99 * std::get<0>(target->forward(next).max(1));
      }
      online->train();
      auto loss = (online->forward(obs).gather(1, actions).squeeze(1) - y).pow(2).mean();
      adam.zero_grad();
      loss.backward();
      adam.clip_grad_norm(10.0);
      adam.step();
    });
    const std::string fast_text = has_fast ? fmt::format("{:10.1f}  [{:7.1f}, {:7.1f}]", fast.median, fast.low, fast.high)
                                           : std::string("none");
    // The acting targets, for the fastest path each network has.
    const double goal = component.name == "mlp" ? 10 : component.name == "tqn" ? 30 : 0;
    const double best = has_fast ? std::min(fast.median, act.median) : act.median;
    const std::string verdict = goal == 0 ? ""
                                : best <= goal ? fmt::format("  (acting target {:.0f} us: met)", goal)
                                                 : fmt::format("  (acting target {:.0f} us: missed by {:.1f} us)", goal, best - goal);
    std::printf("%-8s %10.1f  [%7.1f, %7.1f] %28s %14.1f  [%7.1f, %7.1f]%s\n", component.name.c_str(), act.median, act.low,
                act.high, fast_text.c_str(), update.median, update.low, update.high, verdict.c_str());
  }
}
