// Explorer: picks the behaviour action. A pure function of the step and its generator, so a
// resumed run explores exactly as the uninterrupted one would.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string_view>

#include "rle/config.hpp"
#include "rle/plugin.hpp"
#include "rle/random.hpp"

namespace rle {

struct ExplorerContext {
  std::int64_t total_timesteps = 0;
  std::int64_t n_actions = 0;
};

// The online network's Q-values for the current observation, computed on first call only, so an
// explorer that acts at random costs no forward pass.
using QValues = std::function<std::span<const float>()>;

class Explorer {
 public:
  virtual ~Explorer() = default;
  // `step` counts the environment steps taken before this one (0 for the first action).
  virtual std::int64_t act(const QValues& q_values, std::int64_t step, Generator& rng) = 0;
  // The value logged with each update (epsilon, temperature, ...) and its name.
  virtual double value(std::int64_t step) const = 0;
  virtual std::string_view value_name() const = 0;
};

using ExplorerFactory = Factory<std::unique_ptr<Explorer>, ExplorerContext>;

// A manifest entry for explorer class E (E(const ConfigView&, const ExplorerContext&)).
template <class E>
constexpr rle_component explorer(const char* name, const char* version, const char* description) {
  return component<std::unique_ptr<Explorer>, E, ExplorerContext>(Kind::explorer, name, version, description);
}

}  // namespace rle
