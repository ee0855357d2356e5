// Plugins that break their contracts on purpose, one way per `mode`, for the engine's defences.
#include <torch/nn/modules/linear.h>

#include <array>
#include <cmath>
#include <cstdlib>

#include "rle/environment.hpp"
#include "rle/network.hpp"

namespace {

// A CartPole-sized environment that misbehaves at step `at_step` (counted over its lifetime).
class HostileEnv final : public rle::Environment {
 public:
  static rle::Keys keys() {
    return {rle::Key("mode", std::string("none"), "how to misbehave")
                .one_of({"none", "throw", "nan_obs", "nan_reward", "wrong_size", "bad_reset", "abort"}),
            rle::Key("at_step", std::int64_t{5}, "the step at which to misbehave").min(0)};
  }
  explicit HostileEnv(const rle::ConfigView& config)
      : mode_(config.get_string("mode")), at_step_(config.get_int("at_step")) {
    if (mode_ == "throw") throw std::runtime_error("the factory refuses");
    spec_ = {"Hostile-v0", {{4}, {-1, -1, -1, -1}, {1, 1, 1, 1}}, {2}, std::nullopt, 50};
  }
  const rle::EnvSpec& spec() const override { return spec_; }
  std::span<const float> reset(std::optional<std::uint64_t>) override {
    obs_.fill(0);
    if (mode_ == "bad_reset") return std::span<const float>(obs_).first(2);
    return obs_;
  }
  rle::Step step(std::int64_t action) override {
    const bool now = ++steps_ == at_step_;
    obs_[0] = static_cast<float>(action) * 0.1f;
    if (now && mode_ == "abort") std::abort();
    if (now && mode_ == "nan_obs") obs_[1] = std::nanf("");
    if (now && mode_ == "wrong_size") return {std::span<const float>(obs_).first(3), 1.0, false};
    return {obs_, now && mode_ == "nan_reward" ? std::nan("") : 1.0, steps_ % 10 == 0};
  }

 private:
  std::string mode_;
  std::int64_t at_step_, steps_ = 0;
  rle::EnvSpec spec_;
  std::array<float, 4> obs_{};
};

// A network whose output has the wrong shape, or whose factory throws.
class HostileNet final : public rle::QNetwork {
 public:
  static rle::Keys keys() {
    return {rle::Key("mode", std::string("wrong_shape"), "how to misbehave").one_of({"wrong_shape", "throw"})};
  }
  HostileNet(const rle::ConfigView& config, const rle::NetworkContext& context) {
    if (config.get_string("mode") == "throw") throw std::runtime_error("no network today");
    fc_ = register_module("fc", torch::nn::Linear(context.observation_size, context.n_actions + 1));
  }
  torch::Tensor forward(torch::Tensor x) override { return fc_->forward(x); }

 private:
  torch::nn::Linear fc_{nullptr};
};

}  // namespace

RLE_PLUGIN("hostile", "0.0.1",
           rle::environment<HostileEnv>("hostile_env", "0.0.1", "an environment that breaks its contract on purpose"),
           rle::network<HostileNet>("hostile_net", "0.0.1", "a network that breaks its contract on purpose"))
