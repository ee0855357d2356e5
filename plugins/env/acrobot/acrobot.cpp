// Acrobot-v1, a bit-exact port of Gymnasium 0.29.1's acrobot.py ("book" dynamics of Sutton & Barto,
// no torque noise): swing the tip of a two-link pendulum above the bar.
#include <cmath>

#include "rle/environment.hpp"
#include "rle/pymath.hpp"

namespace {

using rle::py_pow;
using State = std::array<double, 5>;  // theta1, theta2, dtheta1, dtheta2, torque

class Acrobot final : public rle::Environment {
 public:
  static constexpr double dt = 0.2;
  static constexpr double m1 = 1.0, m2 = 1.0, l1 = 1.0, lc1 = 0.5, lc2 = 0.5, I1 = 1.0, I2 = 1.0, g = 9.8;
  static constexpr double pi = M_PI, max_vel_1 = 4 * pi, max_vel_2 = 9 * pi;
  static constexpr double l2 = 1.0;  // LINK_LENGTH_2: only render() needs it
  static constexpr int screen_dim = 500;
  static constexpr std::array<double, 3> avail_torque{-1.0, 0.0, +1.0};

  static rle::Keys keys() { return {}; }

  explicit Acrobot(const rle::ConfigView&) {
    const float v1 = max_vel_1, v2 = max_vel_2;
    spec_ = {.id = "Acrobot-v1",
             .observation = {.shape = {6}, .low = {-1, -1, -1, -1, -v1, -v2}, .high = {1, 1, 1, 1, v1, v2}},
             .action = {.n = 3},
             .reward_threshold = -100.0,
             .max_episode_steps = 500,
             .frame_width = screen_dim,
             .frame_height = screen_dim};
  }

  const rle::EnvSpec& spec() const override { return spec_; }

  std::span<const float> reset(std::optional<std::uint64_t> seed) override {
    rle::reseed(rng_, seed);
    // Gymnasium keeps the reset state in float32; it becomes float64 at the first step.
    for (double& s : state_) s = static_cast<float>(rng_->uniform(-0.1, 0.1));
    return observe();
  }

  rle::Step step(std::int64_t action) override {
    if (action < 0 || action > 2)
      throw rle::EnvironmentError("Acrobot-v1: action " + std::to_string(action) + " is not in Discrete(3)");
    const State y = rk4({state_[0], state_[1], state_[2], state_[3], avail_torque[action]});
    state_ = {wrap(y[0], -pi, pi), wrap(y[1], -pi, pi), std::min(std::max(y[2], -max_vel_1), max_vel_1),
              std::min(std::max(y[3], -max_vel_2), max_vel_2)};
    const bool terminated = -std::cos(state_[0]) - std::cos(state_[1] + state_[0]) > 1.0;
    return {observe(), terminated ? 0.0 : -1.0, terminated};
  }

  std::vector<double> state() const override { return {state_.begin(), state_.end()}; }

  std::span<const float> set_state(std::span<const double> state) override {
    if (state.size() != state_.size()) throw rle::EnvironmentError("Acrobot-v1: set_state() takes 4 values");
    std::copy(state.begin(), state.end(), state_.begin());
    return observe();
  }

  // Gymnasium's render(): the bar's target line, then each link with the joint it hangs from, all
  // through pygame calls that take whole pixels.
  void render(rle::Canvas& canvas) const override {
    constexpr double bound = l1 + l2 + 0.2, scale = screen_dim / (bound * 2), offset = screen_dim / 2.0;
    const auto at = [](double x, double y) { return rle::from_y_up_truncated(x, y, screen_dim); };
    const auto& s = state_;
    // The two joints (the tip gets no circle); Gymnasium's p1 holds (y, x), swapped before drawing.
    const std::array<std::array<double, 2>, 2> joints{
        {{0, 0}, {l1 * std::sin(s[0]) * scale, -l1 * std::cos(s[0]) * scale}}};
    const std::array<double, 2> thetas{s[0] - pi / 2, s[0] + s[1] - pi / 2}, lengths{l1 * scale, l2 * scale};
    canvas.fill({255, 255, 255});
    canvas.line(at(-2.2 * scale + offset, 1 * scale + offset), at(2.2 * scale + offset, 1 * scale + offset), {0, 0, 0});
    for (std::size_t i = 0; i < joints.size(); ++i) {
      const double x = joints[i][0] + offset, y = joints[i][1] + offset;
      const double l = 0, r = lengths[i], t = 0.1 * scale, b = -0.1 * scale;
      const double c = std::cos(thetas[i]), sn = std::sin(thetas[i]);
      const auto turned = [&](double px, double py) { return at(px * c - py * sn + x, px * sn + py * c + y); };
      const rle::Point link[] = {turned(l, b), turned(l, t), turned(r, t), turned(r, b)};
      canvas.polygon(link, {0, 204, 204}, rle::Edge::smooth);
      canvas.circle(at(x, y), std::trunc(0.1 * scale), {204, 204, 0}, rle::Edge::smooth);
    }
  }

 private:
  static State dsdt(const State& s) {
    const double a = s[4], theta1 = s[0], theta2 = s[1], dtheta1 = s[2], dtheta2 = s[3];
    const double d1 =
        m1 * py_pow(lc1, 2) + m2 * (py_pow(l1, 2) + py_pow(lc2, 2) + 2 * l1 * lc2 * std::cos(theta2)) + I1 + I2;
    const double d2 = m2 * (py_pow(lc2, 2) + l1 * lc2 * std::cos(theta2)) + I2;
    const double phi2 = m2 * lc2 * g * std::cos(theta1 + theta2 - pi / 2.0);
    const double phi1 = -m2 * l1 * lc2 * py_pow(dtheta2, 2) * std::sin(theta2) -
                        2 * m2 * l1 * lc2 * dtheta2 * dtheta1 * std::sin(theta2) +
                        (m1 * lc1 + m2 * l1) * g * std::cos(theta1 - pi / 2) + phi2;
    const double ddtheta2 = (a + d2 / d1 * phi1 - m2 * l1 * lc2 * py_pow(dtheta1, 2) * std::sin(theta2) - phi2) /
                            (m2 * py_pow(lc2, 2) + I2 - py_pow(d2, 2) / d1);
    const double ddtheta1 = -(d2 * ddtheta2 + phi1) / d1;
    return {dtheta1, dtheta2, ddtheta1, ddtheta2, 0.0};
  }

  // One classic Runge-Kutta step over [0, dt], in the order of Gymnasium's rk4().
  static State rk4(const State& y0) {
    const double dt2 = dt / 2.0;
    auto shifted = [&](double h, const State& k) {
      State y;
      for (std::size_t i = 0; i < y.size(); ++i) y[i] = y0[i] + h * k[i];
      return y;
    };
    const State k1 = dsdt(y0), k2 = dsdt(shifted(dt2, k1)), k3 = dsdt(shifted(dt2, k2)), k4 = dsdt(shifted(dt, k3));
    State y;
    for (std::size_t i = 0; i < y.size(); ++i) y[i] = y0[i] + dt / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
    return y;
  }

  static double wrap(double x, double m, double M) {
    const double diff = M - m;
    while (x > M) x = x - diff;
    while (x < m) x = x + diff;
    return x;
  }

  std::span<const float> observe() {
    const auto& s = state_;
    obs_ = {float(std::cos(s[0])), float(std::sin(s[0])), float(std::cos(s[1])),
            float(std::sin(s[1])), float(s[2]),           float(s[3])};
    return obs_;
  }

  rle::EnvSpec spec_;
  std::optional<rle::Generator> rng_;
  std::array<double, 4> state_{};
  std::array<float, 6> obs_{};
};

}  // namespace

RLE_PLUGIN("acrobot", "1.1.0",
           rle::environment<Acrobot>("acrobot", "1.1.0",
                                     "Acrobot-v1: swing a two-link pendulum up (Gymnasium, bit-exact)"))
