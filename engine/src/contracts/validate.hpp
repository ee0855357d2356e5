// What the engine checks of what plugins hand it before it uses it. Each check returns what is
// wrong, worded to follow the plugin and its call ("replay plugin 'x' sample() returned a batch
// with size 64, asked for 128"), or nothing. Runs throw it with require(); `engine check` reports
// it. Cheap enough for every step of a release build.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "rle/environment.hpp"
#include "rle/replay.hpp"
#include "setup/boundary.hpp"

namespace rle::engine {

using Violation = std::optional<std::string>;

// Throws the violation as the engine error of `call`: BadInput while building, else RunFailure.
[[noreturn]] void refuse(const std::string& violation, const PluginCall& call);
inline void require(const Violation& violation, const PluginCall& call) {
  if (violation) [[unlikely]]
    refuse(*violation, call);
}

// A usable spec: a shape of positive dimensions whose product (at most 2^24) is the number of
// `low` and `high` entries, low <= high everywhere (infinities allowed, not NaN), 1 to 2^24
// actions, a time limit >= 0, and no frame or one of 1 to 16384 pixels a side.
Violation spec_violation(const EnvSpec& spec);
// `size` finite values.
Violation observation_violation(std::span<const float> observation, std::int64_t size);
Violation reward_violation(double reward);

// What a batch must hold: `size` samples of `observation_size` values, every field of that
// length, actions in [0, n_actions), finite rewards, discounts in [0, 1], finite weights >= 0 and,
// for a buffer with priorities, indices >= 0.
struct BatchShape {
  std::int64_t size, observation_size, n_actions;
  bool uses_priorities;
};
Violation batch_violation(const Batch& batch, const BatchShape& expected);

// A network's output of `rows` observations: [rows, n_actions].
Violation output_violation(std::span<const std::int64_t> sizes, std::int64_t rows, std::int64_t n_actions);
// n_actions finite Q-values of one observation.
Violation q_values_violation(std::span<const float> q_values, std::int64_t n_actions);

Violation action_violation(std::int64_t action, std::int64_t n_actions);
// The explorer's schedule: a finite value, logged under a name that is a CSV column.
Violation schedule_violation(double value);
Violation value_name_violation(std::string_view name);

}  // namespace rle::engine
