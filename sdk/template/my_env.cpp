// A template environment plugin: a corridor of `length` cells. The agent starts in the middle,
// action 0 steps left and action 1 steps right; reaching the right end pays +1 and ends the
// episode, every other step costs `step_cost`. Copy this file to start your own environment.
#include <array>

#include "rle/environment.hpp"

namespace {

class Corridor final : public rle::Environment {
 public:
  // Every config key the plugin reads, with its default, a one-line doc and its valid range.
  static rle::Keys keys() {
    return {rle::Key("length", std::int64_t{8}, "number of cells").min(2),
            rle::Key("step_cost", 0.01, "reward lost on every step that does not reach the goal").min(0)};
  }

  explicit Corridor(const rle::ConfigView& config)
      : length_(config.get_int("length")), step_cost_(config.get_double("step_cost")) {
    spec_ = {.id = "Corridor-v0",
             .observation = {.shape = {1}, .low = {0.0f}, .high = {1.0f}},
             .action = {.n = 2},
             .max_episode_steps = 100,
             .score_target = 1.0};  // engine report's tau: about the best return (the goal's +1)
  }

  const rle::EnvSpec& spec() const override { return spec_; }

  std::span<const float> reset(std::optional<std::uint64_t> seed) override {
    // Draw randomness only from the SDK's generator, so a seed fixes the episode.
    rle::reseed(rng_, seed);
    position_ = length_ / 2 + static_cast<std::int64_t>(rng_->below(2)) - 1;
    return observe();
  }

  rle::Step step(std::int64_t action) override {
    if (action != 0 && action != 1)
      throw rle::EnvironmentError("Corridor-v0: action " + std::to_string(action) + " is not in Discrete(2)");
    position_ = std::max<std::int64_t>(0, position_ + (action == 1 ? 1 : -1));
    const bool goal = position_ >= length_ - 1;
    return {observe(), goal ? 1.0 : -step_cost_, goal};
  }

 private:
  std::span<const float> observe() {
    obs_[0] = static_cast<float>(position_) / static_cast<float>(length_ - 1);
    return obs_;
  }

  std::int64_t length_;
  double step_cost_;
  rle::EnvSpec spec_;
  std::optional<rle::Generator> rng_;
  std::int64_t position_ = 0;
  std::array<float, 1> obs_{};
};

}  // namespace

// The entry point: plugin name and version, then one entry per component it provides.
RLE_PLUGIN("my_env", "0.1.0",
           rle::environment<Corridor>("my_env", "0.1.0", "a corridor: walk right to the goal (rle plugin template)"))
