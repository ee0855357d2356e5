// What MountainCar-v0 and MountainCarContinuous-v0 (Gymnasium 0.29.1) share: the track's bounds,
// the reset (at rest at a random point of the valley floor), the observation (the state in
// float32) and state()/set_state(). Each subclass writes its own step().
#pragma once

#include <array>

#include "rle/environment.hpp"

namespace rle::envs {

class MountainCarTrack : public Environment {
 public:
  static constexpr double min_position = -1.2, max_position = 0.6, max_speed = 0.07;

  const EnvSpec& spec() const override { return spec_; }

  std::span<const float> reset(std::optional<std::uint64_t> seed) override {
    rle::reseed(rng_, seed);
    state_ = {rng_->uniform(-0.6, -0.4), 0.0};
    return observe();
  }

  std::vector<double> state() const override { return {state_.begin(), state_.end()}; }

  std::span<const float> set_state(std::span<const double> state) override {
    if (state.size() != state_.size()) throw EnvironmentError(spec_.id + ": set_state() takes 2 values");
    std::copy(state.begin(), state.end(), state_.begin());
    return observe();
  }

 protected:
  // The subclass sets spec_.action.
  MountainCarTrack(std::string id, double reward_threshold, std::int64_t max_episode_steps) {
    const float x0 = min_position, x1 = max_position, v = max_speed;
    spec_ = {std::move(id), {{2}, {x0, -v}, {x1, v}}, {}, reward_threshold, max_episode_steps};
  }

  std::span<const float> observe() {
    for (std::size_t i = 0; i < state_.size(); ++i) obs_[i] = static_cast<float>(state_[i]);
    return obs_;
  }

  EnvSpec spec_;
  std::array<double, 2> state_{};  // position, velocity

 private:
  std::optional<Generator> rng_;
  std::array<float, 2> obs_{};
};

}  // namespace rle::envs
