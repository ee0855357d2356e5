// Plugins that break their contracts on purpose, one way per `mode`, for the engine's defences:
// the run-time boundary (integration_reliability) and `engine check` (integration_check).
#include <torch/nn/modules/linear.h>
#include <torch/torch.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>

#include "rle/environment.hpp"
#include "rle/explorer.hpp"
#include "rle/network.hpp"
#include "rle/replay.hpp"

namespace {

// A CartPole-sized environment that misbehaves at step `at_step` (counted over its lifetime).
class HostileEnv final : public rle::Environment {
 public:
  static rle::Keys keys() {
    return {rle::Key("mode", std::string("none"), "how to misbehave")
                .one_of({"none", "throw", "throw_int", "step_throws_int", "bad_bounds", "inverted_bounds", "nan_obs",
                         "nan_reward", "wrong_size", "bad_reset", "abort", "nondeterministic", "out_of_bounds",
                         "unseeded_reset"}),
            rle::Key("at_step", std::int64_t{5}, "the step at which to misbehave").min(0),
            rle::Key("may_leave_box", false, "the spec's observations_may_leave_box")};
  }
  explicit HostileEnv(const rle::ConfigView& config)
      : mode_(config.get_string("mode")), at_step_(config.get_int("at_step")) {
    if (mode_ == "throw") throw std::runtime_error("the factory refuses");
    if (mode_ == "throw_int") throw 42;
    spec_ = {.id = "Hostile-v0",
             .observation = {.shape = {4}, .low = {-1, -1, -1, -1}, .high = {1, 1, 1, 1}},
             .action = {.n = 2},
             .max_episode_steps = 50,
             .observations_may_leave_box = config.get_bool("may_leave_box")};
    if (mode_ == "bad_bounds") {
      spec_.observation.low = {-1, -1};
      spec_.observation.high = {1, 1};
    }
    if (mode_ == "inverted_bounds") spec_.observation.low[2] = 2;
  }
  const rle::EnvSpec& spec() const override { return spec_; }
  std::span<const float> reset(std::optional<std::uint64_t> seed) override {
    obs_.fill(0);
    if (mode_ == "bad_reset") return std::span<const float>(obs_).first(2);
    // The stream that reset() continues is not the one the seed fixed: a process-wide count.
    static int resets = 0;
    if (mode_ == "unseeded_reset" && !seed) obs_[3] = static_cast<float>(++resets % 10) * 0.1f;
    return obs_;
  }
  rle::Step step(std::int64_t action) override {
    if (action < 0 || action > 1) throw rle::EnvironmentError("Hostile-v0: action out of range");
    const bool now = ++steps_ == at_step_;
    obs_[0] = static_cast<float>(action) * 0.1f;
    static int calls = 0;  // shared by every instance: two environments drift apart
    if (mode_ == "nondeterministic") obs_[2] = static_cast<float>(++calls % 7) * 0.1f;
    if (now && mode_ == "out_of_bounds") obs_[1] = 3;
    if (now && mode_ == "abort") std::abort();
    if (now && mode_ == "step_throws_int") throw 42;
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

// A network whose output has the wrong shape, whose factory throws, or whose act() fast path
// disagrees with its forward().
class HostileNet final : public rle::QNetwork {
 public:
  static rle::Keys keys() {
    return {rle::Key("mode", std::string("wrong_shape"), "how to misbehave")
                .one_of({"wrong_shape", "throw", "act_disagrees", "noise_throws_int", "batch_shape"})};
  }
  HostileNet(const rle::ConfigView& config, const rle::NetworkContext& context) : mode_(config.get_string("mode")) {
    if (mode_ == "throw") throw std::runtime_error("no network today");
    fc_ = register_module(
        "fc", torch::nn::Linear(context.observation_size, context.n_actions + (mode_ == "wrong_shape" ? 1 : 0)));
  }
  torch::Tensor forward(torch::Tensor x) override {
    auto q = fc_->forward(x);  // batch_shape: right when acting and for the rows checked at build time
    return mode_ == "batch_shape" && x.size(0) > 2 ? torch::cat({q, q.narrow(1, 0, 1)}, 1) : q;
  }
  void resample_noise() override {
    if (mode_ == "noise_throws_int") throw 42;
  }
  bool act(std::span<const float>, std::span<float> q_values) override {
    if (mode_ != "act_disagrees") return false;
    std::fill(q_values.begin(), q_values.end(), 0.5f);
    return true;
  }

 private:
  std::string mode_;
  torch::nn::Linear fc_{nullptr};
};

// A replay buffer whose batches break the contract: half the size asked for, a field shorter than
// the size it claims, a bootstrap discount of 7, a negative importance weight, or a sample() that
// throws something that is not a std::exception.
class HostileReplay final : public rle::ReplayBuffer {
 public:
  static rle::Keys keys() {
    return {rle::Key("mode", std::string("half_batch"), "how to misbehave")
                .one_of({"half_batch", "short_rewards", "discount_7", "negative_weight", "sample_throws_int", "forgets",
                         "save_throws_int", "load_throws"})};
  }
  HostileReplay(const rle::ConfigView& config, const rle::ReplayContext& context)
      : mode_(config.get_string("mode")), obs_size_(context.observation_size) {}
  void add(const rle::Transition&) override { ++size_; }
  std::int64_t size() const override { return size_; }
  void sample(std::int64_t batch_size, rle::Generator&, rle::Batch& batch) override {
    if (mode_ == "sample_throws_int") throw 42;
    batch.resize(mode_ == "half_batch" ? batch_size / 2 : batch_size, obs_size_);
    std::fill(batch.discounts.begin(), batch.discounts.end(), mode_ == "discount_7" ? 7.0f : 0.99f);
    std::fill(batch.weights.begin(), batch.weights.end(), 1.0f);
    if (mode_ == "negative_weight") batch.weights[3] = -1;
    if (mode_ == "short_rewards") batch.rewards.resize(1);
  }
  void save(rle::ByteWriter& out) const override {
    if (mode_ == "save_throws_int") throw 42;
    out.put(size_);
  }
  void load(rle::ByteReader& in) override {
    if (mode_ == "load_throws") throw std::runtime_error("these bytes are not mine");
    size_ = in.get<std::int64_t>() / (mode_ == "forgets" ? 2 : 1);
  }

 private:
  std::string mode_;
  std::int64_t obs_size_, size_ = 0;
};

// An explorer that chooses an action out of range, logs a NaN, or names its value so that it
// cannot be a CSV column.
class HostileExplorer final : public rle::Explorer {
 public:
  static rle::Keys keys() {
    return {rle::Key("mode", std::string("out_of_range"), "how to misbehave")
                .one_of({"out_of_range", "nan_value", "bad_name"})};
  }
  HostileExplorer(const rle::ConfigView& config, const rle::ExplorerContext& context)
      : mode_(config.get_string("mode")), n_actions_(context.n_actions) {}
  std::int64_t act(const rle::QValues&, std::int64_t step, rle::Generator&) override {
    return mode_ == "out_of_range" && step % 100 == 99 ? n_actions_ : 0;
  }
  double value(std::int64_t step) const override { return mode_ == "nan_value" && step == 50 ? std::nan("") : 0; }
  std::string_view value_name() const override { return mode_ == "bad_name" ? "eps,ilon" : "epsilon"; }

 private:
  std::string mode_;
  std::int64_t n_actions_;
};

}  // namespace

RLE_PLUGIN("hostile", "0.0.1",
           rle::environment<HostileEnv>("hostile_env", "0.0.1", "an environment that breaks its contract on purpose"),
           rle::network<HostileNet>("hostile_net", "0.0.1", "a network that breaks its contract on purpose"),
           rle::replay<HostileReplay>("hostile_replay", "0.0.1", "a replay buffer that breaks its contract on purpose"),
           rle::explorer<HostileExplorer>("hostile_explorer", "0.0.1",
                                          "an explorer that breaks its contract on purpose"))
