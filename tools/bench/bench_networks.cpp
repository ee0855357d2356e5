// Acting latency (one greedy action: batch-1 forward in eval mode, no autograd) and update
// latency (one full gradient step at the paper's batch size: target-network forward, online
// forward and backward, gradient clipping, Adam: the engine's) of each network, on Acrobot's
// sizes: the MLP, the paper's TQN and its attend_over = "sample" and "features" designs; then each
// as built for each CPU level alone (lib/rle/levels/LEVEL, plugins/CMakeLists.txt) beside the
// default build, in alternating rounds, since the host's speed drifts, with the MLP's update in
// GFLOP/s beside the fused multiply-add peak of the level it runs (fma_peak.hpp). Median and range
// over repeats. Figures only.
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <map>

#include <fmt/format.h>

#include "rle/kernels/level.hpp"
#define RLE_KERNELS_FILE "fma_peak.hpp"
#include "rle/kernels/each_level.hpp"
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

// A network of the bench: a plugin with keys.
struct Case {
  std::string name, plugin;
  std::map<std::string, Value> keys;
};
const std::vector<Case> kCases{
    {"mlp", "mlp", {}},
    {"tqn", "tqn", {}},
    {"tqn sample", "tqn", {{"attend_over", std::string("sample")}}},
    {"tqn features",
     "tqn",
     {{"attend_over", std::string("features")},
      {"d_model", std::int64_t{16}},
      {"heads", std::int64_t{4}},
      {"positional_encoding", std::string("learned")}}},
};

std::shared_ptr<QNetwork> make(const Component& component, const std::map<std::string, Value>& keys) {
  const ConfigView config("network", component.factory->keys(), keys);
  return factory<NetworkFactory>(component).make(config, NetworkContext{6, 3});
}

// The floating-point operations of the MLP's update (6 -> 256 -> 256 -> 3, batch 128): the target's
// forward pass, the online network's, and its backward pass (every weight gradient, every input
// gradient but the first layer's), 2 per multiply-add.
double mlp_update_flops() {
  const double batch = 128, layers = 6 * 256 + 256 * 256 + 256 * 3, first = 6 * 256;
  return 2 * batch * (3 * layers + (layers - first));
}

// The FMA peak, in GFLOP/s, of level 4, 3 or 1: the median of 5 rounds.
double fma_peak_gflops(int level) {
  std::vector<double> rounds;
  for (int r = 0; r < 5; ++r)
    rounds.push_back((level == 4   ? bench::v4::fma_peak
                      : level == 3 ? bench::v3::fma_peak
                                   : bench::baseline::fma_peak)(level == 1 ? 2'000'000 : 20'000'000) /
                     1e9);
  std::sort(rounds.begin(), rounds.end());
  return rounds[2];
}

// One gradient step of a network at batch 128, as the trainer makes it.
class Update {
 public:
  Update(const Component& component, const std::map<std::string, Value>& keys)
      : online_(make(component, keys)), target_(make(component, keys)), adam_(online_->parameters(), 6.3e-4, 1e-8) {
    torch::manual_seed(0);
    obs_ = torch::randn({128, 6});
    next_ = torch::randn({128, 6});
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
  std::printf("%-13s %28s %28s %34s\n", "network", "act, forward() (us)", "act, fast path (us)",
              "update, batch 128 (us)");
  for (const auto& c : kCases) {
    const Component& component = registry.find(Kind::network, c.plugin);
    auto online = make(component, c.keys);
    const auto one = torch::randn({1, 6});
    online->eval();
    const Figure act = microseconds_per_call(5, 2000, [&] {
      c10::InferenceMode guard;
      online->forward(one).argmax(1);
    });
    std::vector<float> q(3);
    const bool has_fast = online->act({one.data_ptr<float>(), 6}, q);
    const Figure fast = microseconds_per_call(5, 20000, [&] { online->act({one.data_ptr<float>(), 6}, q); });
    Update update(component, c.keys);
    const Figure step = microseconds_per_call(5, 100, std::ref(update));
    const std::string fast_text = has_fast ? figure(fast) : std::string("none");
    // The acting targets, for the fastest path each network has.
    const double goal = c.name == "mlp" ? 10 : c.name == "tqn" ? 30 : 0;
    const double best = has_fast ? std::min(fast.median, act.median) : act.median;
    const std::string verdict =
        goal == 0      ? ""
        : best <= goal ? fmt::format("  (acting target {:.0f} us: met)", goal)
                       : fmt::format("  (acting target {:.0f} us: missed by {:.1f} us)", goal, best - goal);
    std::printf("%-13s %s %28s %s%s\n", c.name.c_str(), figure(act).c_str(), fast_text.c_str(),
                figure(step, 14).c_str(), verdict.c_str());
  }
}

// A build of the plugins: its name, the CPU level its kernels run, its registry.
struct Build {
  std::string name;
  int level;
  Registry registry;
};

// The update and the acting fast path of a network in each build, round by round; for the MLP its
// update's GFLOP/s and their share of the FMA peak of the level each build runs.
void levels(const Case& c, const std::vector<Build>& builds, const std::map<int, double>& peaks, int rounds) {
  struct Run {
    const Build* build;
    Update update;
    std::shared_ptr<QNetwork> actor;
    std::vector<double> updates, acts;
  };
  std::vector<Run> runs;
  for (const auto& build : builds) {
    const Component& component = build.registry.find(Kind::network, c.plugin);
    runs.push_back({&build, Update(component, c.keys), make(component, c.keys), {}, {}});
    runs.back().actor->eval();
  }
  const auto one = torch::randn({1, 6});
  std::vector<float> q(3);
  for (int r = 0; r < rounds; ++r)
    for (auto& run : runs) {
      if (r == 0) run.update(), run.actor->act({one.data_ptr<float>(), 6}, q);  // warm-up
      run.updates.push_back(time_round(c.plugin == "tqn" ? 40 : 100, std::ref(run.update)));
      run.acts.push_back(time_round(5000, [&] { run.actor->act({one.data_ptr<float>(), 6}, q); }));
    }
  const double base = summarize(runs.front().updates).median;
  for (const auto& run : runs) {
    const Figure update = summarize(run.updates), act = summarize(run.acts);
    const double ratio = update.median / base;
    std::string note;
    // The targets: each TQN's AVX2-only build's step within 1.5x of the default build's on this
    // CPU; the MLP's update at 60% or more of the FMA peak of the level it runs.
    if (c.plugin == "tqn" && run.build->level == 3 && run.build->name != builds.front().name)
      note = ratio <= 1.5 ? "  (target 1.5x: met)" : fmt::format("  (target 1.5x: missed by {:.2f}x)", ratio - 1.5);
    if (c.plugin == "mlp") {
      const double gflops = mlp_update_flops() / update.median / 1e3, share = gflops / peaks.at(run.build->level);
      note = fmt::format("  {:6.1f} GFLOP/s, {:3.0f}% of the level's FMA peak (target 60%: {})", gflops, 100 * share,
                         share >= 0.6 ? "met" : "missed");
    }
    std::printf("%-13s %-32s %s us %5.2fx   act %s us%s\n", c.name.c_str(), run.build->name.c_str(),
                figure(update).c_str(), ratio, figure(act, 6).c_str(), note.c_str());
  }
}

}  // namespace

int main() {
  configure_torch(1);
  const int cpu = rle::simd::cpu_level();
  std::printf("kernels: this CPU runs the %s level\n", rle::simd::level_name(cpu));
  std::map<int, double> peaks;
  for (const int level : {4, 3, 1})
    if (level <= cpu) {
      peaks[level] = fma_peak_gflops(level);
      std::printf("FMA peak, %s: %.1f GFLOP/s (one thread)\n", rle::simd::level_name(level), peaks[level]);
    }
  std::vector<Build> builds;
  builds.push_back(
      {fmt::format("default ({})", rle::simd::level_name(cpu)), cpu, Registry(plugin_search_path({}, {}))});
  latencies(builds.front().registry);
  const auto levels_dir =
      std::filesystem::read_symlink("/proc/self/exe").parent_path() / ".." / "lib" / "rle" / "levels";
  for (const auto& [level, name] : {std::pair{3, "x86-64-v3"}, std::pair{1, "x86-64"}})
    if (level <= cpu)  // this CPU can run it
      builds.push_back(
          {std::string(name) + " alone", level, Registry(std::vector<std::filesystem::path>{levels_dir / name})});
  std::printf(
      "== update (batch 128) and act (fast path) of each CPU level's build alone beside the default build "
      "(median [min, max] of 7 alternating rounds)\n");
  for (const auto& c : kCases) levels(c, builds, peaks, 7);
}
