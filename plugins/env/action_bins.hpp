// Discrete actions for a Gymnasium environment whose action space is a one-dimensional float32 Box
// (Pendulum-v1, MountainCarContinuous-v0), so that the DQN family, whose action space is Discrete,
// can play it: action i of n is a fixed value a_i of [low, high], passed to the dynamics as the
// float32 Gymnasium would receive.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "rle/config.hpp"
#include "rle/error.hpp"

namespace rle::envs {

class ActionBins {
 public:
  // `what` names the continuous action, e.g. "torque in [-2, 2]".
  static Keys keys(const std::string& what) {
    return {
        Key("action_bins", std::int64_t{5}, "number of discrete actions n, each a " + what + " (see bin_mode)").min(2),
        Key("bin_mode", std::string("endpoints"),
            "endpoints: a_i = low + i (high - low) / (n - 1), both extremes included (as much DQN literature); "
            "centers: the midpoints of n equal bins, a_i = (e_i + e_(i+1)) / 2 with e_j = low + j (high - low) / n "
            "(Gymnasium's DiscretizeAction); in float64 as numpy.linspace, then rounded to float32")
            .one_of({"endpoints", "centers"}),
    };
  }

  ActionBins(const ConfigView& config, double low, double high) {
    const std::int64_t n = config.get_int("action_bins");
    const bool centers = config.get_string("bin_mode") == "centers";
    for (std::int64_t i = 0; i < n; ++i) {
      const double a = centers ? 0.5 * (linspace(low, high, n + 1, i) + linspace(low, high, n + 1, i + 1))
                               : linspace(low, high, n, i);
      values_.push_back(static_cast<float>(a));
    }
  }

  std::int64_t size() const { return static_cast<std::int64_t>(values_.size()); }

  // The value of action `action`; an action outside 0..n-1 is an EnvironmentError naming `env_id`.
  float at(std::int64_t action, const std::string& env_id) const {
    if (action < 0 || action >= size())
      throw EnvironmentError(env_id + ": action " + std::to_string(action) + " is not in Discrete(" +
                             std::to_string(size()) + ")");
    return values_[static_cast<std::size_t>(action)];
  }

 private:
  // numpy.linspace(low, high, num)[i] in float64: i * step + low, the last point exactly `high`.
  static double linspace(double low, double high, std::int64_t num, std::int64_t i) {
    if (i == num - 1) return high;
    return static_cast<double>(i) * ((high - low) / static_cast<double>(num - 1)) + low;
  }

  std::vector<float> values_;
};

}  // namespace rle::envs
