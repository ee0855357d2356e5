#include "train/contracts.hpp"

#include <cmath>

#include <fmt/format.h>

#include "errors.hpp"
#include "setup/config.hpp"
#include "setup/registry.hpp"

namespace rle::engine {
namespace {

constexpr std::int64_t kMaxElements = std::int64_t{1} << 24;

}  // namespace

std::unique_ptr<Environment> make_environment(const Plan& plan) {
  const std::string& name = plan.env.component->name;
  std::unique_ptr<Environment> env;
  try {
    env = factory<EnvironmentFactory>(*plan.env.component).make(plan.env.config);
  } catch (const ConfigError&) {
    throw;
  } catch (const std::exception& e) {
    throw BadInput("environment plugin '" + name + "' failed to build: " + e.what());
  } catch (...) {
    throw BadInput("environment plugin '" + name +
                   "' failed to build: it threw something that is not a std::exception");
  }
  if (!env) throw BadInput("environment plugin '" + name + "' failed to build: its factory returned nothing");
  check_spec(env->spec(), name);
  return env;
}

void check_spec(const EnvSpec& spec, const std::string& env_plugin) {
  auto refuse = [&](const std::string& what) {
    throw BadInput("environment plugin '" + env_plugin + "' has an unusable spec: " + what);
  };
  const Box& box = spec.observation;
  if (box.shape.empty()) refuse("the observation shape is empty");
  std::int64_t elements = 1;
  for (const std::int64_t d : box.shape) {
    if (d <= 0) refuse(fmt::format("the observation shape has a dimension of {}", d));
    if (elements > kMaxElements / d) refuse("the observation has more than 2^24 elements");
    elements *= d;
  }
  if (static_cast<std::int64_t>(box.low.size()) != elements || static_cast<std::int64_t>(box.high.size()) != elements)
    refuse(fmt::format("observation low and high have {} and {} entries for a shape of {} elements", box.low.size(),
                       box.high.size(), elements));
  for (std::int64_t i = 0; i < elements; ++i)
    if (!(box.low[i] <= box.high[i]))  // NaN fails too
      refuse(fmt::format("observation low[{}] = {} is not <= high[{}] = {}", i, box.low[i], i, box.high[i]));
  if (spec.action.n < 1 || spec.action.n > kMaxElements) refuse(fmt::format("{} actions", spec.action.n));
  if (spec.max_episode_steps < 0) refuse(fmt::format("a time limit of {}", spec.max_episode_steps));
  const bool no_frame = spec.frame_width == 0 && spec.frame_height == 0;
  if (!no_frame &&
      (spec.frame_width < 1 || spec.frame_height < 1 || spec.frame_width > 16384 || spec.frame_height > 16384))
    refuse(fmt::format("a frame of {} x {} pixels", spec.frame_width, spec.frame_height));
}

void check_batch(const Batch& b, std::int64_t requested, std::int64_t observation_size, std::int64_t n_actions,
                 bool uses_priorities, const std::string& replay_plugin) {
  auto refuse = [&](const std::string& what) {
    throw RunFailure("replay plugin '" + replay_plugin + "' returned a batch with " + what);
  };
  if (b.size != requested) refuse(fmt::format("size {}, asked for {}", b.size, requested));
  if (b.observation_size != observation_size)
    refuse(fmt::format("observation_size {}, the environment's is {}", b.observation_size, observation_size));
  const auto rows = static_cast<std::size_t>(requested), values = rows * static_cast<std::size_t>(observation_size);
  auto length = [&](const char* field, std::size_t got, std::size_t expected) {
    if (got != expected) refuse(fmt::format("{} {} entries, expected {}", field, got, expected));
  };
  length("observations", b.observations.size(), values);
  length("next_observations", b.next_observations.size(), values);
  length("actions", b.actions.size(), rows);
  length("rewards", b.rewards.size(), rows);
  length("discounts", b.discounts.size(), rows);
  length("weights", b.weights.size(), rows);
  if (uses_priorities) length("indices", b.indices.size(), rows);
  for (std::size_t i = 0; i < rows; ++i) {
    if (b.actions[i] < 0 || b.actions[i] >= n_actions)
      refuse(fmt::format("actions[{}] = {}, not in [0, {})", i, b.actions[i], n_actions));
    if (!std::isfinite(b.rewards[i])) refuse(fmt::format("rewards[{}] = {}", i, b.rewards[i]));
    if (!(b.discounts[i] >= 0 && b.discounts[i] <= 1))
      refuse(fmt::format("discounts[{}] = {}, not in [0, 1]", i, b.discounts[i]));
    if (!(std::isfinite(b.weights[i]) && b.weights[i] >= 0))
      refuse(fmt::format("weights[{}] = {}, not finite and >= 0", i, b.weights[i]));
    if (uses_priorities && b.indices[i] < 0) refuse(fmt::format("indices[{}] = {}", i, b.indices[i]));
  }
  for (std::size_t i = 0; i < values; ++i)
    if (!std::isfinite(b.observations[i]) || !std::isfinite(b.next_observations[i]))
      refuse(fmt::format("a non-finite observation value at {}", i));
}

}  // namespace rle::engine
