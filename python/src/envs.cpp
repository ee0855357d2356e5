#include "envs.hpp"

#include <algorithm>

#include <fmt/format.h>

#include "contracts/components.hpp"
#include "contracts/validate.hpp"
#include "errors.hpp"
#include "setup/boundary.hpp"
#include "setup/registry.hpp"

namespace fs = std::filesystem;

namespace rle::python {
namespace {

using engine::Plan;
using engine::PluginCall;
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

Stepper::Stepper(const Plan& plan, bool time_limit)
    : env_(engine::make_environment(plan)), spec_(env_->spec()), name_(plan.env.component->name) {
  limit_ = time_limit ? plan.time_limit(spec_) : 0;
}

std::span<const float> Stepper::checked(std::span<const float> observation, const char* what) const {
  engine::require(engine::observation_violation(observation, spec_.observation.size()),
                  PluginCall{Kind::environment, name_, what});
  return observation;
}

std::span<const float> Stepper::reset(std::optional<std::uint64_t> seed) {
  const PluginCall call{Kind::environment, name_, "reset()"};
  const auto observation = checked(engine::plugin_call(call, [&] { return env_->reset(seed); }), "reset()");
  elapsed_ = 0;
  reset_ = true;
  return observation;
}

Transition Stepper::step(std::int64_t action) {
  if (!reset_) throw engine::BadInput(fmt::format("rle.make('{}'): step() before reset()", name_));
  if (action < 0 || action >= spec_.action.n)
    throw engine::BadInput(
        fmt::format("rle.make('{}'): action {} is not in Discrete({})", name_, action, spec_.action.n));
  const PluginCall call{Kind::environment, name_, "step()"};
  const Step s = engine::plugin_call(call, [&] { return env_->step(action); });
  engine::require(engine::reward_violation(s.reward), call);
  ++elapsed_;
  return {checked(s.observation, "step()"), s.reward, s.terminated, limit_ > 0 && elapsed_ >= limit_};
}

}  // namespace rle::python
