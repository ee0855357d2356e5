#include "envs.hpp"

#include <algorithm>

#include <fmt/format.h>

#include "contracts/components.hpp"
#include "errors.hpp"
#include "setup/registry.hpp"

namespace fs = std::filesystem;

namespace rle::python {
namespace {

using engine::Plan;
using engine::RawConfig;
using engine::Registry;

// A registry opens and hashes every plugin file on its path: one per path for the process, like
// the libraries it loads (never unloaded).
const Registry& registry_for(const EnvRequest& request) {
  static std::map<std::vector<fs::path>, std::unique_ptr<Registry>> registries;
  const auto path = engine::plugin_search_path(request.plugin_path, {request.own_plugins});
  auto& registry = registries[path];
  if (!registry) {
    auto loaded = std::make_unique<Registry>(path);
    loaded->require_no_rejected();
    registry = std::move(loaded);
  }
  return *registry;
}

}  // namespace

Plan environment_plan(const EnvRequest& request) {
  const Registry& registry = registry_for(request);
  RawConfig raw;
  raw.file = fmt::format("rle.make('{}')", request.name);
  engine::set_value(raw, "env", "plugin", request.name, raw.file.string());
  for (const auto& [key, value] : request.keys)
    engine::set_value(raw, "env", key, value, fmt::format("rle.make('{}', {}=...)", request.name, key));
  return engine::resolve(raw, registry);
}

std::vector<std::string> environment_names(const EnvRequest& search) {
  std::vector<std::string> names;
  for (const auto& component : registry_for(search).components())
    if (component.kind == Kind::environment) names.push_back(component.name);
  std::sort(names.begin(), names.end());
  return names;
}

Stepper::Stepper(const Plan& plan, bool time_limit) : env_(engine::make_environment(plan), plan.env.component->name) {
  limit_ = time_limit ? plan.time_limit(env_.spec()) : 0;
}

std::span<const float> Stepper::reset(std::optional<std::uint64_t> seed) {
  const auto observation = env_.reset(seed);
  elapsed_ = 0;
  reset_ = true;
  return observation;
}

Transition Stepper::step(std::int64_t action) {
  const std::string& name = env_.name();
  if (!reset_) throw engine::BadInput(fmt::format("rle.make('{}'): step() before reset()", name));
  if (action < 0 || action >= spec().action.n)
    throw engine::BadInput(
        fmt::format("rle.make('{}'): action {} is not in Discrete({})", name, action, spec().action.n));
  const Step s = env_.step(action);
  ++elapsed_;
  return {s.observation, s.reward, s.terminated, limit_ > 0 && elapsed_ >= limit_};
}

}  // namespace rle::python
