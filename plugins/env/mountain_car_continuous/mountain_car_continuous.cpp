// MountainCarContinuous-v0, a port of Gymnasium 0.29.1's continuous_mountain_car.py with discrete
// actions (../action_bins.hpp): the force is the float32 value of the action's bin, and the
// dynamics, reward and termination are Gymnasium's for that value, bit for bit (with numpy 1.x:
// numpy 2's promotion rules would keep `3 * position` and `force * power` in float32).
#include <algorithm>
#include <cmath>

#include "../action_bins.hpp"
#include "../mountain_car/track.hpp"
#include "rle/pymath.hpp"

namespace {

using rle::py_pow;

class MountainCarContinuous final : public rle::envs::MountainCarTrack {
 public:
  static constexpr double min_action = -1.0, max_action = 1.0;
  static constexpr double goal_position = 0.45, goal_velocity = 0, power = 0.0015;

  static rle::Keys keys() { return rle::envs::ActionBins::keys("force in [-1, 1]"); }

  explicit MountainCarContinuous(const rle::ConfigView& config)
      : MountainCarTrack("MountainCarContinuous-v0", 90.0, 999, goal_position), bins_(config, min_action, max_action) {
    spec_.action = {bins_.size()};
  }

  rle::Step step(std::int64_t action) override {
    // Every bin lies in [min_action, max_action], so Gymnasium's clipping of the force leaves it as is.
    const float force = bins_.at(action, spec_.id);
    auto [position, velocity] = state_;  // float64 after a reset, float32 values after a step
    velocity += force * power - 0.0025 * std::cos(3 * position);
    velocity = std::min(std::max(velocity, -max_speed), max_speed);
    position += velocity;
    position = std::min(std::max(position, min_position), max_position);
    if (position == min_position && velocity < 0) velocity = 0;
    const bool terminated = position >= goal_position && velocity >= goal_velocity;
    const double reward = (terminated ? 100.0 : 0.0) - py_pow(force, 2) * 0.1;
    // Gymnasium keeps the state as float32 from here on.
    state_ = {static_cast<float>(position), static_cast<float>(velocity)};
    return {observe(), reward, terminated};
  }

 private:
  rle::envs::ActionBins bins_;
};

}  // namespace

RLE_PLUGIN("mountain_car_continuous", "1.1.0",
           rle::environment<MountainCarContinuous>("mountain_car_continuous", "1.1.0",
                                                   "MountainCarContinuous-v0 with action_bins discrete forces "
                                                   "(Gymnasium's dynamics, bit-exact)"))
