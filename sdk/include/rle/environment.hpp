// Environment: Gymnasium's reset/step, minus the time limit (the engine applies it).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "rle/canvas.hpp"
#include "rle/config.hpp"
#include "rle/error.hpp"
#include "rle/plugin.hpp"
#include "rle/random.hpp"

namespace rle {

// A box of float32 observations (Gymnasium's spaces.Box).
struct Box {
  // Every field has a default initialiser, so that a designated initialiser may leave any out.
  std::vector<std::int64_t> shape{};
  std::vector<float> low{}, high{};  // flattened, one entry per element
  std::int64_t size() const {
    std::int64_t n = 1;
    for (auto d : shape) n *= d;
    return n;
  }
};

// n actions, 0..n-1 (Gymnasium's spaces.Discrete).
struct Discrete {
  std::int64_t n = 0;
};

struct EnvSpec {
  std::string id{};  // e.g. "CartPole-v1"
  Box observation{};
  Discrete action{};
  std::optional<double> reward_threshold{};  // Gymnasium's "solved" return, if it has one
  std::int64_t max_episode_steps = 0;        // Gymnasium's TimeLimit default
  // The native frame of render() in pixels (Gymnasium's default screen size); 0 x 0: the
  // environment does not render.
  int frame_width = 0, frame_height = 0;
  // The return that scores 1 when engine report normalises returns (rliable's tau, the worst
  // return seen scoring 0); unset: the reward threshold.
  std::optional<double> score_target{};
  // Whether its own observations may leave `observation`'s box (Gymnasium's LunarLander's do
  // while the lander flies off): engine check then warns about them instead of failing.
  bool observations_may_leave_box = false;
};

struct Step {
  std::span<const float> observation;  // valid until the next reset/step
  double reward = 0;
  bool terminated = false;
};

// Deterministic given its reset seed and the actions played. As in Gymnasium, a seed reseeds the
// environment's generator; reset() without one continues its stream.
class Environment {
 public:
  virtual ~Environment() = default;
  virtual const EnvSpec& spec() const = 0;
  virtual std::span<const float> reset(std::optional<std::uint64_t> seed) = 0;
  virtual Step step(std::int64_t action) = 0;

  // Optional: the small physical state (Gymnasium's `env.unwrapped.state`), empty when the
  // environment does not expose one. set_state() returns the observation of the new state.
  virtual std::vector<double> state() const { return {}; }
  virtual std::span<const float> set_state(std::span<const double> state);

  // Optional: draws the current state on `canvas`, in the coordinates of the native frame
  // (spec().frame_width x frame_height), as Gymnasium's render() draws it. Rendering never
  // changes what reset() and step() return. It may switch on decorations that only frames show,
  // from the next step on (LunarLander's engine particles: render the reset state to see them
  // all); an environment that renders sets the frame size in its spec.
  virtual void render(Canvas& canvas) const;
};

inline std::span<const float> Environment::set_state(std::span<const double>) {
  throw EnvironmentError(spec().id + " does not support set_state()");
}

inline void Environment::render(Canvas&) const { throw EnvironmentError(spec().id + " does not render"); }

using EnvironmentFactory = Factory<std::unique_ptr<Environment>>;

// A manifest entry for environment class Env (Env(const ConfigView&), static Keys keys()).
template <class Env>
constexpr rle_component environment(const char* name, const char* version, const char* description) {
  return component<std::unique_ptr<Environment>, Env>(Kind::environment, name, version, description);
}

}  // namespace rle
