// MountainCar-v0, a bit-exact port of Gymnasium 0.29.1's mountain_car.py (Moore 1990): rock an
// underpowered car out of a valley and up the right hill.
#include <algorithm>
#include <cmath>
#include <random>

#include "rle/environment.hpp"

namespace {

class MountainCar final : public rle::Environment {
 public:
  static constexpr double min_position = -1.2, max_position = 0.6, max_speed = 0.07, goal_position = 0.5;
  static constexpr double goal_velocity = 0, force = 0.001, gravity = 0.0025;

  static rle::Keys keys() { return {}; }

  explicit MountainCar(const rle::ConfigView&) {
    const float x0 = min_position, x1 = max_position, v = max_speed;
    spec_ = {"MountainCar-v0", {{2}, {x0, -v}, {x1, v}}, {3}, -110.0, 200};
  }

  const rle::EnvSpec& spec() const override { return spec_; }

  std::span<const float> reset(std::optional<std::uint64_t> seed) override {
    if (seed || !rng_) rng_.emplace(seed ? *seed : std::random_device{}());
    state_ = {rng_->uniform(-0.6, -0.4), 0.0};
    return observe();
  }

  // Actions 0, 1 and 2 accelerate left, not at all and right.
  rle::Step step(std::int64_t action) override {
    if (action < 0 || action > 2)
      throw rle::EnvironmentError("MountainCar-v0: action " + std::to_string(action) + " is not in Discrete(3)");
    auto [position, velocity] = state_;
    velocity += static_cast<double>(action - 1) * force + std::cos(3 * position) * (-gravity);
    velocity = std::clamp(velocity, -max_speed, max_speed);
    position += velocity;
    position = std::clamp(position, min_position, max_position);
    if (position == min_position && velocity < 0) velocity = 0;  // an inelastic stop at the left wall
    state_ = {position, velocity};
    const bool terminated = position >= goal_position && velocity >= goal_velocity;
    return {observe(), -1.0, terminated};
  }

  std::vector<double> state() const override { return {state_.begin(), state_.end()}; }

  std::span<const float> set_state(std::span<const double> state) override {
    if (state.size() != state_.size()) throw rle::EnvironmentError("MountainCar-v0: set_state() takes 2 values");
    std::copy(state.begin(), state.end(), state_.begin());
    return observe();
  }

 private:
  std::span<const float> observe() {
    for (std::size_t i = 0; i < state_.size(); ++i) obs_[i] = static_cast<float>(state_[i]);
    return obs_;
  }

  rle::EnvSpec spec_;
  std::optional<rle::Generator> rng_;
  std::array<double, 2> state_{};  // position, velocity
  std::array<float, 2> obs_{};
};

}  // namespace

RLE_PLUGIN("mountain_car", "1.0.0",
           rle::environment<MountainCar>("mountain_car", "1.0.0",
                                         "MountainCar-v0: rock a car up a hill (Gymnasium, bit-exact)"))
