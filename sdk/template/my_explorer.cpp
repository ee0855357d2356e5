// A template explorer plugin: epsilon-greedy with Mnih et al. (2015)'s schedule, epsilon annealed
// linearly from `initial_epsilon` to `final_epsilon` over the first `decay_steps` steps, then
// constant:
//   epsilon(t) = initial + (final - initial) * min(1, t / decay_steps)
//   a_t = a uniformly random action with probability epsilon(t), else argmax_a Q(s_t, a).
// Copy this file to start your own explorer.
#include <algorithm>

#include "rle/explorer.hpp"

namespace {

class MyExplorer final : public rle::Explorer {
 public:
  static rle::Keys keys() {
    return {rle::Key("initial_epsilon", 1.0, "epsilon at the first step").min(0).max(1),
            rle::Key("final_epsilon", 0.1, "epsilon from decay_steps on").min(0).max(1),
            rle::Key("decay_steps", std::int64_t{1000}, "steps over which epsilon falls linearly").min(1)};
  }

  MyExplorer(const rle::ConfigView& config, const rle::ExplorerContext& context)
      : initial_(config.get_double("initial_epsilon")),
        final_(config.get_double("final_epsilon")),
        decay_steps_(config.get_int("decay_steps")),
        n_actions_(context.n_actions) {}

  // What the engine logs with each update (updates.csv's epsilon column, TensorBoard).
  double value(std::int64_t step) const override {
    const double progress = std::min(1.0, static_cast<double>(step) / static_cast<double>(decay_steps_));
    return initial_ + (final_ - initial_) * progress;
  }
  std::string_view value_name() const override { return "epsilon"; }

  // A pure function of the step and `rng` (the engine's exploration stream), so that a resumed run
  // explores as the uninterrupted one. q_values() runs the network only when it is called.
  std::int64_t act(const rle::QValues& q_values, std::int64_t step, rle::Generator& rng) override {
    if (rng.random() < value(step)) return static_cast<std::int64_t>(rng.below(static_cast<std::uint64_t>(n_actions_)));
    const auto q = q_values();
    return std::ranges::max_element(q) - q.begin();
  }

 private:
  double initial_, final_;
  std::int64_t decay_steps_, n_actions_;
};

}  // namespace

// The entry point: plugin name and version, then one entry per component it provides.
RLE_PLUGIN("my_explorer", "0.1.0",
           rle::explorer<MyExplorer>("my_explorer", "0.1.0",
                                     "epsilon-greedy, epsilon falling linearly over decay_steps (rle plugin template)"))
