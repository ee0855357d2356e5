// Epsilon-greedy with Stable-Baselines3's schedule: epsilon falls from exploration_initial_eps to
// exploration_final_eps over the first exploration_fraction of total_timesteps, then stays
// there; linearly (SB3's), or exponentially (../schedule.hpp).
#include <algorithm>
#include <limits>

#include "../schedule.hpp"
#include "rle/explorer.hpp"

namespace {

class EpsilonGreedy final : public rle::Explorer {
 public:
  static rle::Keys keys() { return rle::explore::schedule_keys("eps", 1.0, 0.05, 0.1, 1.0); }

  EpsilonGreedy(const rle::ConfigView& config, const rle::ExplorerContext& context)
      : epsilon_(config, "eps", context.total_timesteps), n_actions_(context.n_actions) {}

  double value(std::int64_t step) const override { return epsilon_.at(step); }
  std::string_view value_name() const override { return "epsilon"; }

  std::int64_t act(const rle::QValues& q_values, std::int64_t step, rle::Generator& rng) override {
    if (rng.random() < value(step)) return static_cast<std::int64_t>(rng.below(static_cast<std::uint64_t>(n_actions_)));
    auto q = q_values();
    return std::max_element(q.begin(), q.end()) - q.begin();
  }

 private:
  rle::explore::Schedule epsilon_;
  std::int64_t n_actions_;
};

// The action of the largest Q-value, always: for networks that explore by themselves (noisy
// nets), and for evaluation-like runs.
class Greedy final : public rle::Explorer {
 public:
  static rle::Keys keys() { return {}; }
  Greedy(const rle::ConfigView&, const rle::ExplorerContext&) {}

  double value(std::int64_t) const override { return 0; }
  std::string_view value_name() const override { return "epsilon"; }
  std::int64_t act(const rle::QValues& q_values, std::int64_t, rle::Generator&) override {
    auto q = q_values();
    return std::max_element(q.begin(), q.end()) - q.begin();
  }
};

}  // namespace

RLE_PLUGIN("epsilon_greedy", "1.1.0",
           rle::explorer<EpsilonGreedy>("epsilon_greedy", "1.1.0",
                                        "epsilon-greedy with SB3's linear (or an exponential) schedule"),
           rle::explorer<Greedy>("greedy", "1.0.0", "the greedy action, argmax Q, always (for noisy nets)"))
