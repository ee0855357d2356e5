// CartPole-v1, a bit-exact port of Gymnasium 0.29.1's cartpole.py (Barto, Sutton & Anderson 1983).
#include <cmath>
#include <limits>

#include "rle/environment.hpp"
#include "rle/pymath.hpp"

namespace {

using rle::py_pow;

class CartPole final : public rle::Environment {
 public:
  static constexpr double gravity = 9.8, masscart = 1.0, masspole = 0.1;
  static constexpr double total_mass = masspole + masscart;
  static constexpr double length = 0.5;  // half the pole's length
  static constexpr double polemass_length = masspole * length;
  static constexpr double force_mag = 10.0, tau = 0.02;  // seconds between state updates
  static constexpr double theta_threshold_radians = 12 * 2 * M_PI / 360, x_threshold = 2.4;

  static rle::Keys keys() { return {}; }

  explicit CartPole(const rle::ConfigView&) {
    constexpr float inf = std::numeric_limits<float>::max();
    const float x = x_threshold * 2, theta = theta_threshold_radians * 2;
    spec_ = {"CartPole-v1", {{4}, {-x, -inf, -theta, -inf}, {x, inf, theta, inf}}, {2}, 475.0, 500};
  }

  const rle::EnvSpec& spec() const override { return spec_; }

  std::span<const float> reset(std::optional<std::uint64_t> seed) override {
    rle::reseed(rng_, seed);
    for (double& s : state_) s = rng_->uniform(-0.05, 0.05);
    return observe();
  }

  rle::Step step(std::int64_t action) override {
    if (action != 0 && action != 1)
      throw rle::EnvironmentError("CartPole-v1: action " + std::to_string(action) + " is not in Discrete(2)");
    auto [x, x_dot, theta, theta_dot] = state_;
    const double force = action == 1 ? force_mag : -force_mag;
    const double costheta = std::cos(theta), sintheta = std::sin(theta);
    const double temp = (force + polemass_length * py_pow(theta_dot, 2) * sintheta) / total_mass;
    const double thetaacc = (gravity * sintheta - costheta * temp) /
                            (length * (4.0 / 3.0 - masspole * py_pow(costheta, 2) / total_mass));
    const double xacc = temp - polemass_length * thetaacc * costheta / total_mass;
    // Euler integration: each position moves with the old velocity.
    x = x + tau * x_dot;
    x_dot = x_dot + tau * xacc;
    theta = theta + tau * theta_dot;
    theta_dot = theta_dot + tau * thetaacc;
    state_ = {x, x_dot, theta, theta_dot};
    const bool terminated =
        x < -x_threshold || x > x_threshold || theta < -theta_threshold_radians || theta > theta_threshold_radians;
    return {observe(), 1.0, terminated};
  }

  std::vector<double> state() const override { return {state_.begin(), state_.end()}; }

  std::span<const float> set_state(std::span<const double> state) override {
    if (state.size() != state_.size()) throw rle::EnvironmentError("CartPole-v1: set_state() takes 4 values");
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
  std::array<double, 4> state_{};  // x, x_dot, theta, theta_dot
  std::array<float, 4> obs_{};
};

}  // namespace

RLE_PLUGIN("cartpole", "1.0.0",
           rle::environment<CartPole>("cartpole", "1.0.0", "CartPole-v1: balance a pole on a cart (Gymnasium, bit-exact)"))
