// An exploration schedule over the steps of a run (SB3's get_linear_fn, and its geometric twin):
// from `initial` at step 0 to `final` at fraction * total_timesteps, then `final`. Linear
// interpolates the value; exponential its logarithm (initial * (final / initial)^progress), so
// that it falls by the same factor in every equal stretch of steps.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>

#include "rle/config.hpp"
#include "rle/error.hpp"

namespace rle::explore {

class Schedule {
 public:
  // Keys named `<prefix>initial_<what>`, ... as the explorer declares them (schedule_keys).
  Schedule(const ConfigView& config, const std::string& what, std::int64_t total_timesteps)
      : fraction_(config.get_double("exploration_fraction")),
        initial_(config.get_double("exploration_initial_" + what)),
        final_(config.get_double("exploration_final_" + what)),
        exponential_(config.get_string("exploration_schedule") == "exponential"),
        total_(total_timesteps) {
    if (exponential_ && (initial_ <= 0 || final_ <= 0))
      throw ConfigError(config.table() + ".exploration_schedule",
                        config.table() + ".exploration_schedule = \"exponential\" needs exploration_initial_" + what +
                            " and exploration_final_" + what + " > 0");
  }

  double at(std::int64_t step) const {
    const double decay_steps = fraction_ * static_cast<double>(total_);
    const double progress = decay_steps > 0 ? std::min(1.0, static_cast<double>(step) / decay_steps) : 1.0;
    if (exponential_) return initial_ * std::pow(final_ / initial_, progress);
    return initial_ + progress * (final_ - initial_);
  }

 private:
  double fraction_, initial_, final_;
  bool exponential_;
  std::int64_t total_;
};

// The schedule's keys for a value called `what` (eps, temperature), with its defaults.
inline Keys schedule_keys(const std::string& what, double initial, double final, double fraction, double max_value) {
  return {
      Key("exploration_fraction", fraction, "fraction of total_timesteps over which " + what + " decays").min(0).max(1),
      Key("exploration_initial_" + what, initial, what + " at the first step").min(0).max(max_value),
      Key("exploration_final_" + what, final, what + " after the decay").min(0).max(max_value),
      Key("exploration_schedule", std::string("linear"),
          "linear (SB3's), or exponential: the logarithm of " + what + " falls linearly (initial and final > 0)")
          .one_of({"linear", "exponential"}),
  };
}

}  // namespace rle::explore
