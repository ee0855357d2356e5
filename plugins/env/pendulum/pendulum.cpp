// Pendulum-v1, a port of Gymnasium 0.29.1's pendulum.py with discrete actions (../action_bins.hpp):
// the torque is the float32 value of the action's bin, and the dynamics, reward and observation
// are Gymnasium's for that value, bit for bit, as numpy computes them with libm's sin, cos and pow
// (numpy on AVX-512 CPUs uses Intel's SVML instead, which differs in the last bit; see docs/components.md).
#include <algorithm>
#include <cmath>

#include "../action_bins.hpp"
#include "rle/environment.hpp"
#include "rle/pymath.hpp"

namespace {

using rle::py_pow;

// numpy's float64 `a % b` (npy_divmod): fmod's remainder, moved to the sign of b.
double py_mod(double a, double b) {
  double mod = std::fmod(a, b);
  if (mod == 0) return std::copysign(0.0, b);
  if ((b < 0) != (mod < 0)) mod += b;
  return mod;
}

double angle_normalize(double x) { return py_mod(x + M_PI, 2 * M_PI) - M_PI; }

class Pendulum final : public rle::Environment {
 public:
  static constexpr double max_speed = 8, max_torque = 2.0, dt = 0.05, g = 10.0, m = 1.0, l = 1.0;
  static constexpr int screen_dim = 500;

  static rle::Keys keys() { return rle::envs::ActionBins::keys("torque in [-2, 2]"); }

  explicit Pendulum(const rle::ConfigView& config) : bins_(config, -max_torque, max_torque) {
    const float v = max_speed;
    spec_ = {.id = "Pendulum-v1",
             .observation = {.shape = {3}, .low = {-1, -1, -v}, .high = {1, 1, v}},
             .action = {.n = bins_.size()},
             .max_episode_steps = 200,
             .frame_width = screen_dim,
             .frame_height = screen_dim,
             .score_target = -150.0};  // no reward threshold: about what rl-baselines3-zoo's best agents score
  }

  const rle::EnvSpec& spec() const override { return spec_; }

  std::span<const float> reset(std::optional<std::uint64_t> seed) override {
    rle::reseed(rng_, seed);
    const double theta = rng_->uniform(-M_PI, M_PI);
    state_ = {theta, rng_->uniform(-1.0, 1.0)};
    return observe();
  }

  rle::Step step(std::int64_t action) override {
    // Every bin lies in [-max_torque, max_torque], so Gymnasium's np.clip leaves the torque as is.
    const float u = bins_.at(action, spec_.id);
    const auto [th, thdot] = state_;
    const double costs = py_pow(angle_normalize(th), 2) + 0.1 * py_pow(thdot, 2) + 0.001 * py_pow(u, 2);
    double newthdot = thdot + (3 * g / (2 * l) * std::sin(th) + 3.0 / (m * l * l) * u) * dt;
    newthdot = std::clamp(newthdot, -max_speed, max_speed);
    const double newth = th + newthdot * dt;
    state_ = {newth, newthdot};
    return {observe(), -costs, false};
  }

  std::vector<double> state() const override { return {state_.begin(), state_.end()}; }

  std::span<const float> set_state(std::span<const double> state) override {
    if (state.size() != state_.size()) throw rle::EnvironmentError("Pendulum-v1: set_state() takes 2 values");
    std::copy(state.begin(), state.end(), state_.begin());
    return observe();
  }

  // Gymnasium's frame without its torque arrow: a bitmap (assets/clockwise.png) scaled to the last
  // action, which the Canvas cannot draw; the reset state, which has no last action, is exact.
  void render(rle::Canvas& canvas) const override {
    constexpr double scale = screen_dim / (2.2 * 2), offset = screen_dim / 2;
    constexpr double rod_length = 1 * scale, rod_width = 0.2 * scale;
    const auto at = [](double x, double y) { return rle::from_y_up_truncated(x, y, screen_dim); };
    const double angle = state_[0] + M_PI / 2, c = std::cos(angle), s = std::sin(angle);
    const auto turned = [&](double x, double y) { return at(x * c - y * s + offset, x * s + y * c + offset); };
    constexpr rle::Rgb red{204, 77, 77};
    canvas.fill({255, 255, 255});
    const rle::Point rod[] = {turned(0, -rod_width / 2), turned(0, rod_width / 2), turned(rod_length, rod_width / 2),
                              turned(rod_length, -rod_width / 2)};
    canvas.polygon(rod, red, rle::Edge::smooth);
    canvas.circle(at(offset, offset), std::trunc(rod_width / 2), red, rle::Edge::smooth);
    canvas.circle(turned(rod_length, 0), std::trunc(rod_width / 2), red, rle::Edge::smooth);
    canvas.circle(at(offset, offset), std::trunc(0.05 * scale), {0, 0, 0}, rle::Edge::smooth);  // the axle
  }

 private:
  std::span<const float> observe() {
    const auto [theta, thetadot] = state_;
    obs_ = {static_cast<float>(std::cos(theta)), static_cast<float>(std::sin(theta)), static_cast<float>(thetadot)};
    return obs_;
  }

  rle::envs::ActionBins bins_;
  rle::EnvSpec spec_;
  std::optional<rle::Generator> rng_;
  std::array<double, 2> state_{};  // theta (0 is upright), theta_dot
  std::array<float, 3> obs_{};
};

}  // namespace

RLE_PLUGIN("pendulum", "1.1.0",
           rle::environment<Pendulum>("pendulum", "1.1.0",
                                      "Pendulum-v1 with action_bins discrete torques: swing up and balance "
                                      "(Gymnasium's dynamics, bit-exact)"))
