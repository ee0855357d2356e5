// MountainCar-v0, a bit-exact port of Gymnasium 0.29.1's mountain_car.py (Moore 1990): rock an
// underpowered car out of a valley and up the right hill.
#include <algorithm>
#include <cmath>

#include "track.hpp"

namespace {

class MountainCar final : public rle::envs::MountainCarTrack {
 public:
  static constexpr double goal_position = 0.5, goal_velocity = 0, force = 0.001, gravity = 0.0025;

  static rle::Keys keys() { return {}; }

  explicit MountainCar(const rle::ConfigView&) : MountainCarTrack("MountainCar-v0", -110.0, 200, goal_position) {
    spec_.action = {3};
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
};

}  // namespace

RLE_PLUGIN("mountain_car", "1.1.0",
           rle::environment<MountainCar>("mountain_car", "1.1.0",
                                         "MountainCar-v0: rock a car up a hill (Gymnasium, bit-exact)"))
