// What the engine checks of what plugins hand it before it uses it: an environment's spec when it
// is built, every replay batch. The errors name the plugin, the field and the value.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "rle/environment.hpp"
#include "rle/replay.hpp"

namespace rle::engine {

struct Plan;

// The plan's environment, built and its spec checked. A ConfigError goes on as it is (the caller
// locates it in the config); anything else the factory throws is BadInput naming the plugin.
std::unique_ptr<Environment> make_environment(const Plan& plan);

// BadInput unless the spec is usable: a shape of positive dimensions whose product (at most 2^24)
// is the number of `low` and `high` entries, low <= high everywhere (infinities allowed, not NaN),
// 1 to 2^24 actions, a time limit >= 0, and no frame or one of 1 to 16384 pixels a side.
void check_spec(const EnvSpec& spec, const std::string& env_plugin);

// RunFailure unless `batch` holds `requested` samples of `observation_size` values with every
// field of that length, actions in [0, n_actions), finite rewards, discounts in [0, 1], finite
// weights >= 0 and, for a buffer with priorities, indices >= 0.
void check_batch(const Batch& batch, std::int64_t requested, std::int64_t observation_size, std::int64_t n_actions,
                 bool uses_priorities, const std::string& replay_plugin);

}  // namespace rle::engine
