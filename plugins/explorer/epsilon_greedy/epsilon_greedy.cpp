// Epsilon-greedy with Stable-Baselines3's linear schedule: epsilon falls from
// exploration_initial_eps to exploration_final_eps over the first exploration_fraction of
// total_timesteps, then stays there.
#include <algorithm>

#include "rle/explorer.hpp"

namespace {

class EpsilonGreedy final : public rle::Explorer {
 public:
  static rle::Keys keys() {
    return {
        rle::Key("exploration_fraction", 0.1, "fraction of total_timesteps over which epsilon decays").min(0).max(1),
        rle::Key("exploration_initial_eps", 1.0, "epsilon at the first step").min(0).max(1),
        rle::Key("exploration_final_eps", 0.05, "epsilon after the decay").min(0).max(1),
    };
  }

  EpsilonGreedy(const rle::ConfigView& config, const rle::ExplorerContext& context)
      : fraction_(config.get_double("exploration_fraction")),
        initial_(config.get_double("exploration_initial_eps")),
        final_(config.get_double("exploration_final_eps")),
        total_(context.total_timesteps),
        n_actions_(context.n_actions) {}

  double value(std::int64_t step) const override {
    const double decay_steps = fraction_ * static_cast<double>(total_);
    const double progress = decay_steps > 0 ? std::min(1.0, static_cast<double>(step) / decay_steps) : 1.0;
    return initial_ + progress * (final_ - initial_);
  }

  std::string_view value_name() const override { return "epsilon"; }

  std::int64_t act(const rle::QValues& q_values, std::int64_t step, rle::Generator& rng) override {
    if (rng.random() < value(step)) return static_cast<std::int64_t>(rng.below(static_cast<std::uint64_t>(n_actions_)));
    auto q = q_values();
    return std::max_element(q.begin(), q.end()) - q.begin();
  }

 private:
  double fraction_, initial_, final_;
  std::int64_t total_, n_actions_;
};

}  // namespace

RLE_PLUGIN("epsilon_greedy", "1.0.0",
           rle::explorer<EpsilonGreedy>("epsilon_greedy", "1.0.0", "epsilon-greedy with SB3's linear epsilon schedule"))
