// MountainCarContinuous-v0, a port of Gymnasium 0.29.1's continuous_mountain_car.py with discrete
// actions (../action_bins.hpp): the force is the float32 value of the action's bin, and the
// dynamics, reward and termination are Gymnasium's for that value, bit for bit (with numpy 1.x:
// numpy 2's promotion rules would keep `3 * position` and `force * power` in float32).
#include <algorithm>
#include <cmath>
#include <random>

#include "../action_bins.hpp"
#include "rle/environment.hpp"
#include "rle/pymath.hpp"

namespace {

using rle::py_pow;

class MountainCarContinuous final : public rle::Environment {
 public:
  static constexpr double min_action = -1.0, max_action = 1.0;
  static constexpr double min_position = -1.2, max_position = 0.6, max_speed = 0.07;
  static constexpr double goal_position = 0.45, goal_velocity = 0, power = 0.0015;

  static rle::Keys keys() { return rle::envs::ActionBins::keys("force in [-1, 1]"); }

  explicit MountainCarContinuous(const rle::ConfigView& config) : bins_(config, min_action, max_action) {
    const float x0 = min_position, x1 = max_position, v = max_speed;
    spec_ = {"MountainCarContinuous-v0", {{2}, {x0, -v}, {x1, v}}, {bins_.size()}, 90.0, 999};
  }

  const rle::EnvSpec& spec() const override { return spec_; }

  std::span<const float> reset(std::optional<std::uint64_t> seed) override {
    if (seed || !rng_) rng_.emplace(seed ? *seed : std::random_device{}());
    state_ = {rng_->uniform(-0.6, -0.4), 0.0};  // float64 until the first step stores float32
    return observe();
  }

  rle::Step step(std::int64_t action) override {
    // Every bin lies in [min_action, max_action], so Gymnasium's clipping of the force leaves it as is.
    const float force = bins_.at(action, spec_.id);
    auto [position, velocity] = state_;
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

  std::vector<double> state() const override { return {state_.begin(), state_.end()}; }

  std::span<const float> set_state(std::span<const double> state) override {
    if (state.size() != state_.size())
      throw rle::EnvironmentError("MountainCarContinuous-v0: set_state() takes 2 values");
    std::copy(state.begin(), state.end(), state_.begin());
    return observe();
  }

 private:
  std::span<const float> observe() {
    for (std::size_t i = 0; i < state_.size(); ++i) obs_[i] = static_cast<float>(state_[i]);
    return obs_;
  }

  rle::envs::ActionBins bins_;
  rle::EnvSpec spec_;
  std::optional<rle::Generator> rng_;
  std::array<double, 2> state_{};  // position, velocity
  std::array<float, 2> obs_{};
};

}  // namespace

RLE_PLUGIN("mountain_car_continuous", "1.0.0",
           rle::environment<MountainCarContinuous>("mountain_car_continuous", "1.0.0",
                                                   "MountainCarContinuous-v0 with action_bins discrete forces "
                                                   "(Gymnasium's dynamics, bit-exact)"))
