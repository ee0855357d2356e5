// What MountainCar-v0 and MountainCarContinuous-v0 (Gymnasium 0.29.1) share: the track's bounds,
// the reset (at rest at a random point of the valley floor), the observation (the state in
// float32), state()/set_state() and the frame (Gymnasium's render(): the track, the car, the goal's
// flag). Each subclass writes its own step().
#pragma once

#include <array>
#include <cmath>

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

  void render(Canvas& canvas) const override {
    constexpr double scale = screen_width / (max_position - min_position), carwidth = 40, carheight = 20;
    constexpr double clearance = 10;
    const auto smooth_at = [](double x, double y) { return from_y_up(x, y, screen_height); };
    const auto at = [](double x, double y) { return from_y_up_truncated(x, y, screen_height); };
    canvas.fill({255, 255, 255});

    std::array<Point, 100> track;  // numpy's linspace over the positions: aalines keep the fractions
    for (std::size_t i = 0; i < track.size(); ++i) {
      const double x = i + 1 == track.size()
                           ? max_position
                           : min_position + static_cast<double>(i) * ((max_position - min_position) / 99);
      track[i] = smooth_at((x - min_position) * scale, height(x) * scale);
    }
    canvas.path(track, false, {0, 0, 0}, Edge::smooth, 1);

    // The car's corners and wheels turned by cos(3 pos) radians (Gymnasium's angle), on the track.
    const double pos = state_[0], angle = std::cos(3 * pos), c = std::cos(angle), s = std::sin(angle);
    const double x0 = (pos - min_position) * scale, y0 = clearance + height(pos) * scale;
    const auto turned = [&](double x, double y) { return std::array{x * c - y * s + x0, x * s + y * c + y0}; };
    std::array<Point, 4> car;
    const std::array<std::array<double, 2>, 4> corners{
        {{-carwidth / 2, 0}, {-carwidth / 2, carheight}, {carwidth / 2, carheight}, {carwidth / 2, 0}}};
    for (std::size_t i = 0; i < car.size(); ++i) {
      const auto p = turned(corners[i][0], corners[i][1]);
      car[i] = at(p[0], p[1]);
    }
    canvas.polygon(car, {0, 0, 0}, Edge::smooth);
    for (const double wheel : {carwidth / 4, -carwidth / 4}) {
      const auto p = turned(wheel, 0);
      canvas.circle(at(p[0], p[1]), std::trunc(carheight / 2.5), {128, 128, 128}, Edge::smooth);
    }

    const double flagx = std::trunc((goal_ - min_position) * scale), flagy1 = std::trunc(height(goal_) * scale);
    const double flagy2 = flagy1 + 50;
    canvas.line(at(flagx, flagy1), at(flagx, flagy2), {0, 0, 0});
    const Point flag[] = {at(flagx, flagy2), at(flagx, flagy2 - 10), at(flagx + 25, flagy2 - 5)};
    canvas.polygon(flag, {204, 204, 0}, Edge::smooth);
  }

 protected:
  // The subclass sets spec_.action.
  MountainCarTrack(std::string id, double reward_threshold, std::int64_t max_episode_steps, double goal_position)
      : goal_(goal_position) {
    const float x0 = min_position, x1 = max_position, v = max_speed;
    spec_ = {.id = std::move(id),
             .observation = {.shape = {2}, .low = {x0, -v}, .high = {x1, v}},
             .reward_threshold = reward_threshold,
             .max_episode_steps = max_episode_steps,
             .frame_width = screen_width,
             .frame_height = screen_height};
  }

  static constexpr int screen_width = 600, screen_height = 400;
  static double height(double x) { return std::sin(3 * x) * .45 + .55; }

  std::span<const float> observe() {
    for (std::size_t i = 0; i < state_.size(); ++i) obs_[i] = static_cast<float>(state_[i]);
    return obs_;
  }

  EnvSpec spec_;
  std::array<double, 2> state_{};  // position, velocity

 private:
  double goal_;  // where the flag stands
  std::optional<Generator> rng_;
  std::array<float, 2> obs_{};
};

}  // namespace rle::envs
