// Acting latency (one greedy action: batch-1 forward in eval mode, no autograd) and update
// latency (one full gradient step at the paper's batch size: target-network forward, online
// forward and backward, gradient clipping, Adam: the engine's) of each network plugin, on
// Acrobot's sizes; then the TQN and the MLP as built for each CPU level alone (lib/rle/levels/LEVEL,
// plugins/CMakeLists.txt) beside the default build, in alternating rounds, since the host's speed
// drifts. Median and range over repeats. Figures only.
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>

#include <fmt/format.h>

#include "rle/kernels/level.hpp"
#include "rle/network.hpp"
#include "runtime/threads.hpp"
#include "setup/registry.hpp"
#include "train/adam.hpp"

using namespace rle;
using namespace rle::engine;

namespace {

struct Figure {
  double median, low, high;  // microseconds per call
};

Figure summarize(std::vector<double> per_call) {
  std::sort(per_call.begin(), per_call.end());
  return {per_call[per_call.size() / 2], per_call.front(), per_call.back()};
}

// Microseconds per call of f, one figure per round.
double time_round(int calls, const std::function<void()>& f) {
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < calls; ++i) f();
  return std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count() / calls;
}

Figure microseconds_per_call(int repeats, int calls, const std::function<void()>& f) {
  f();  // warm-up
  std::vector<double> per_call;
  for (int r = 0; r < repeats; ++r) per_call.push_back(time_round(calls, f));
  return summarize(per_call);
}

std::shared_ptr<QNetwork> make(const Component& component) {
  const ConfigView config("network", component.factory->keys(), {});
  return factory<NetworkFactory>(component).make(config, NetworkContext{6, 3});
}

// One gradient step of a network at batch 128, as the trainer makes it.
class Update {
 public:
  explicit Update(const Component& component)
      : online_(make(component)), target_(make(component)), adam_(online_->parameters(), 6.3e-4, 1e-8) {
    torch::manual_seed(0);
    obs_ = torch::randn({128, 6}), next_ = torch::randn({128, 6});
    actions_ = torch::randint(3, {128, 1}, torch::kInt64);
    target_->eval();
  }
  void operator()() {
    torch::Tensor y;
    {
      torch::NoGradGuard no_grad;
      y = 0.99 * std::get<0>(target_->forward(next_).max(1));
    }
    online_->train();
    auto loss = (online_->forward(obs_).gather(1, actions_).squeeze(1) - y).pow(2).mean();
    adam_.zero_grad();
    loss.backward();
    adam_.clip_grad_norm(10.0);
    adam_.step();
  }

 private:
  std::shared_ptr<QNetwork> online_, target_;
  Adam adam_;
  torch::Tensor obs_, next_, actions_;
};

std::string figure(const Figure& f, int width = 10) {
  return fmt::format("{:{}.1f}  [{:7.1f}, {:7.1f}]", f.median, width, f.low, f.high);
}

void latencies(const Registry& registry) {
  std::printf("%-8s %28s %28s %34s\n", "network", "act, forward() (us)", "act, fast path (us)",
              "update, batch 128 (us)");
  for (const auto& component : registry.components()) {
    if (component.kind != Kind::network) continue;
    auto online = make(component);
    const auto one = torch::randn({1, 6});
    online->eval();
    const Figure act = microseconds_per_call(5, 2000, [&] {
      c10::InferenceMode guard;
      online->forward(one).argmax(1);
    });
    std::vector<float> q(3);
    const bool has_fast = online->act({one.data_ptr<float>(), 6}, q);
    const Figure fast = microseconds_per_call(5, 20000, [&] { online->act({one.data_ptr<float>(), 6}, q); });
    Update update(component);
    const Figure step = microseconds_per_call(5, 100, std::ref(update));
    const std::string fast_text = has_fast ? figure(fast) : std::string("none");
    // The acting targets, for the fastest path each network has.
    const double goal = component.name == "mlp" ? 10 : component.name == "tqn" ? 30 : 0;
    const double best = has_fast ? std::min(fast.median, act.median) : act.median;
    const std::string verdict =
        goal == 0      ? ""
        : best <= goal ? fmt::format("  (acting target {:.0f} us: met)", goal)
                       : fmt::format("  (acting target {:.0f} us: missed by {:.1f} us)", goal, best - goal);
    std::printf("%-8s %s %28s %s%s\n", component.name.c_str(), figure(act).c_str(), fast_text.c_str(),
                figure(step, 14).c_str(), verdict.c_str());
  }
}

// The update and the acting fast path of `plugin` in the default build and in each single-level
// build, round by round.
void levels(const std::string& plugin, const Registry& registry,
            const std::vector<std::pair<std::string, Registry>>& builds, int rounds) {
  struct Run {
    std::string build;
    Update update;
    std::shared_ptr<QNetwork> actor;
    std::vector<double> updates, acts;
  };
  std::vector<Run> runs;
  auto add = [&](std::string build, const Component& component) {
    runs.push_back({std::move(build), Update(component), make(component), {}, {}});
    runs.back().actor->eval();
  };
  add(fmt::format("default ({})", rle::simd::level_name(rle::simd::cpu_level())), registry.find(Kind::network, plugin));
  for (const auto& [level, single] : builds) add(level + " alone", single.find(Kind::network, plugin));
  const auto one = torch::randn({1, 6});
  std::vector<float> q(3);
  for (int r = 0; r < rounds; ++r)
    for (auto& run : runs) {
      if (r == 0) run.update(), run.actor->act({one.data_ptr<float>(), 6}, q);  // warm-up
      run.updates.push_back(time_round(plugin == "tqn" ? 40 : 100, std::ref(run.update)));
      run.acts.push_back(time_round(5000, [&] { run.actor->act({one.data_ptr<float>(), 6}, q); }));
    }
  const double base = summarize(runs.front().updates).median;
  for (const auto& run : runs) {
    const Figure update = summarize(run.updates), act = summarize(run.acts);
    const double ratio = update.median / base;
    // The TQN's target: the AVX2-only build's step within 1.6x of the default build's on this CPU.
    std::string verdict;
    if (plugin == "tqn" && run.build.starts_with("x86-64-v3"))
      verdict = ratio <= 1.6 ? "  (target 1.6x: met)" : fmt::format("  (target 1.6x: missed by {:.2f}x)", ratio - 1.6);
    std::printf("%-8s %-32s %s us %5.2fx   act %s us%s\n", plugin.c_str(), run.build.c_str(), figure(update).c_str(),
                ratio, figure(act, 6).c_str(), verdict.c_str());
  }
}

}  // namespace

int main() {
  configure_torch(1);
  const Registry registry(plugin_search_path({}, {}));
  std::printf("kernels: this CPU runs the %s level\n", rle::simd::level_name(rle::simd::cpu_level()));
  latencies(registry);

  std::vector<std::pair<std::string, Registry>> builds;
  const auto levels_dir =
      std::filesystem::read_symlink("/proc/self/exe").parent_path() / ".." / "lib" / "rle" / "levels";
  for (const std::string level : {"x86-64-v3", "x86-64"}) {
    if (level == "x86-64-v3" && rle::simd::cpu_level() < 3) continue;  // this CPU cannot run it
    builds.emplace_back(level, Registry(std::vector<std::filesystem::path>{levels_dir / level}));
  }
  std::printf(
      "== update (batch 128) and act (fast path) of each CPU level's build alone beside the default build "
      "(median [min, max] of 7 alternating rounds)\n");
  for (const std::string plugin : {"tqn", "mlp"}) levels(plugin, registry, builds, 7);
}
