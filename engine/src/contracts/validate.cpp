#include "contracts/validate.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "errors.hpp"

namespace rle::engine {
namespace {

constexpr std::int64_t kMaxElements = std::int64_t{1} << 24;

bool all_finite(std::span<const float> values) {
  return std::all_of(values.begin(), values.end(), [](float x) { return std::isfinite(x); });
}

}  // namespace

void refuse(const std::string& violation, const PluginCall& call) {
  const std::string message = describe(call) + " " + violation;
  if (call.stage == Stage::build) throw BadInput(message);
  throw RunFailure(message);
}

Violation spec_violation(const EnvSpec& spec) {
  auto unusable = [](const std::string& what) { return "has an unusable spec: " + what; };
  const Box& box = spec.observation;
  if (box.shape.empty()) return unusable("the observation shape is empty");
  std::int64_t elements = 1;
  for (const std::int64_t d : box.shape) {
    if (d <= 0) return unusable(fmt::format("the observation shape has a dimension of {}", d));
    if (elements > kMaxElements / d) return unusable("the observation has more than 2^24 elements");
    elements *= d;
  }
  if (static_cast<std::int64_t>(box.low.size()) != elements || static_cast<std::int64_t>(box.high.size()) != elements)
    return unusable(fmt::format("observation low and high have {} and {} entries for a shape of {} elements",
                                box.low.size(), box.high.size(), elements));
  for (std::int64_t i = 0; i < elements; ++i)
    if (!(box.low[i] <= box.high[i]))  // NaN fails too
      return unusable(fmt::format("observation low[{}] = {} is not <= high[{}] = {}", i, box.low[i], i, box.high[i]));
  if (spec.action.n < 1 || spec.action.n > kMaxElements) return unusable(fmt::format("{} actions", spec.action.n));
  if (spec.max_episode_steps < 0) return unusable(fmt::format("a time limit of {}", spec.max_episode_steps));
  const bool no_frame = spec.frame_width == 0 && spec.frame_height == 0;
  if (!no_frame &&
      (spec.frame_width < 1 || spec.frame_height < 1 || spec.frame_width > 16384 || spec.frame_height > 16384))
    return unusable(fmt::format("a frame of {} x {} pixels", spec.frame_width, spec.frame_height));
  return std::nullopt;
}

Violation observation_violation(std::span<const float> observation, std::int64_t size) {
  if (static_cast<std::int64_t>(observation.size()) != size)
    return fmt::format("returned {} observation values, its spec says {}", observation.size(), size);
  if (!all_finite(observation)) return "returned a non-finite observation";
  return std::nullopt;
}

Violation reward_violation(double reward) {
  if (!std::isfinite(reward)) return fmt::format("returned a non-finite reward ({})", reward);
  return std::nullopt;
}

Violation batch_violation(const Batch& b, const BatchShape& expected) {
  auto with = [](const std::string& what) { return "returned a batch with " + what; };
  if (b.size != expected.size) return with(fmt::format("size {}, asked for {}", b.size, expected.size));
  if (b.observation_size != expected.observation_size)
    return with(
        fmt::format("observation_size {}, the environment's is {}", b.observation_size, expected.observation_size));
  const auto rows = static_cast<std::size_t>(expected.size);
  const auto values = rows * static_cast<std::size_t>(expected.observation_size);
  const std::pair<const char*, std::pair<std::size_t, std::size_t>> lengths[] = {
      {"observations", {b.observations.size(), values}},
      {"next_observations", {b.next_observations.size(), values}},
      {"actions", {b.actions.size(), rows}},
      {"rewards", {b.rewards.size(), rows}},
      {"discounts", {b.discounts.size(), rows}},
      {"weights", {b.weights.size(), rows}},
      {"indices", {expected.uses_priorities ? b.indices.size() : rows, rows}}};
  for (const auto& [field, got_expected] : lengths)
    if (got_expected.first != got_expected.second)
      return with(fmt::format("{} {} entries, expected {}", field, got_expected.first, got_expected.second));
  for (std::size_t i = 0; i < rows; ++i) {
    if (b.actions[i] < 0 || b.actions[i] >= expected.n_actions)
      return with(fmt::format("actions[{}] = {}, not in [0, {})", i, b.actions[i], expected.n_actions));
    if (!std::isfinite(b.rewards[i])) return with(fmt::format("rewards[{}] = {}", i, b.rewards[i]));
    if (!(b.discounts[i] >= 0 && b.discounts[i] <= 1))
      return with(fmt::format("discounts[{}] = {}, not in [0, 1]", i, b.discounts[i]));
    if (!(std::isfinite(b.weights[i]) && b.weights[i] >= 0))
      return with(fmt::format("weights[{}] = {}, not finite and >= 0", i, b.weights[i]));
    if (expected.uses_priorities && b.indices[i] < 0) return with(fmt::format("indices[{}] = {}", i, b.indices[i]));
  }
  if (!all_finite(b.observations) || !all_finite(b.next_observations)) return with("a non-finite observation value");
  return std::nullopt;
}

Violation output_violation(std::span<const std::int64_t> sizes, std::int64_t rows, std::int64_t n_actions) {
  if (sizes.size() == 2 && sizes[0] == rows && sizes[1] == n_actions) return std::nullopt;
  return fmt::format("maps {} observations to [{}], expected [{}, {}]", rows, fmt::join(sizes, ", "), rows, n_actions);
}

Violation q_values_violation(std::span<const float> q_values, std::int64_t n_actions) {
  if (static_cast<std::int64_t>(q_values.size()) != n_actions)
    return fmt::format("returned {} Q-values for one observation, expected {}", q_values.size(), n_actions);
  if (!all_finite(q_values)) return "returned a non-finite Q-value";
  return std::nullopt;
}

Violation action_violation(std::int64_t action, std::int64_t n_actions) {
  if (action >= 0 && action < n_actions) return std::nullopt;
  return fmt::format("chose action {}, not in [0, {})", action, n_actions);
}

Violation schedule_violation(double value) {
  if (std::isfinite(value)) return std::nullopt;
  return fmt::format("returned a schedule value of {}", value);
}

Violation value_name_violation(std::string_view name) {
  const bool column = !name.empty() && name.size() <= 64 && std::all_of(name.begin(), name.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_';
  });
  if (column) return std::nullopt;
  return fmt::format("names its schedule value '{}', not 1 to 64 letters, digits or _ (a CSV column)", name);
}

}  // namespace rle::engine
