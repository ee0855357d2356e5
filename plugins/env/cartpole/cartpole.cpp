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
  static constexpr int screen_width = 600, screen_height = 400;

  static rle::Keys keys() { return {}; }

  explicit CartPole(const rle::ConfigView&) {
    constexpr float inf = std::numeric_limits<float>::max();
    const float x = x_threshold * 2, theta = theta_threshold_radians * 2;
    spec_ = {.id = "CartPole-v1",
             .observation = {.shape = {4}, .low = {-x, -inf, -theta, -inf}, .high = {x, inf, theta, inf}},
             .action = {.n = 2},
             .reward_threshold = 475.0,
             .max_episode_steps = 500,
             .frame_width = screen_width,
             .frame_height = screen_height,
             .score_target = 500.0};  // the paper's: a whole episode's return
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
    const double thetaacc =
        (gravity * sintheta - costheta * temp) / (length * (4.0 / 3.0 - masspole * py_pow(costheta, 2) / total_mass));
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

  // Gymnasium's render(), all of it through pygame.gfxdraw, which takes whole pixels.
  void render(rle::Canvas& canvas) const override {
    constexpr double scale = screen_width / (x_threshold * 2);
    constexpr double polewidth = 10.0, polelen = scale * (2 * length), cartwidth = 50.0, cartheight = 30.0;
    constexpr double axleoffset = cartheight / 4.0, carty = 100;  // the top of the cart
    const auto at = [](double x, double y) { return rle::from_y_up_truncated(x, y, screen_height); };
    const double cartx = state_[0] * scale + screen_width / 2.0;  // the middle of the cart
    canvas.fill({255, 255, 255});

    const double l = -cartwidth / 2, r = cartwidth / 2, t = cartheight / 2, b = -cartheight / 2;
    const rle::Point cart[] = {at(cartx + l, carty + b), at(cartx + l, carty + t), at(cartx + r, carty + t),
                               at(cartx + r, carty + b)};
    canvas.polygon(cart, {0, 0, 0}, rle::Edge::smooth);

    // The pole's corners turned by -theta (pygame's Vector2.rotate_rad), from the axle.
    const double pl = -polewidth / 2, pr = polewidth / 2, pt = polelen - polewidth / 2, pb = -polewidth / 2;
    const double c = std::cos(-state_[2]), s = std::sin(-state_[2]);
    const auto turned = [&](double x, double y) {
      return at(x * c - y * s + cartx, x * s + y * c + carty + axleoffset);
    };
    const rle::Point pole[] = {turned(pl, pb), turned(pl, pt), turned(pr, pt), turned(pr, pb)};
    canvas.polygon(pole, {202, 152, 101}, rle::Edge::smooth);

    canvas.circle(at(cartx, carty + axleoffset), std::trunc(polewidth / 2), {129, 132, 203}, rle::Edge::smooth);
    canvas.line(at(0, carty), at(screen_width - 1, carty), {0, 0, 0});  // the track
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

RLE_PLUGIN("cartpole", "1.2.0",
           rle::environment<CartPole>("cartpole", "1.2.0",
                                      "CartPole-v1: balance a pole on a cart (Gymnasium, bit-exact)"))
