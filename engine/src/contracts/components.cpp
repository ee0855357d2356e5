#include "contracts/components.hpp"

#include <torch/torch.h>

#include "contracts/validate.hpp"
#include "errors.hpp"
#include "rle/network.hpp"
#include "setup/boundary.hpp"
#include "setup/registry.hpp"

namespace rle::engine {
namespace {

// The role's factory called at the boundary; nothing returned is refused too.
template <class FactoryT, class... Context>
auto build(Kind kind, const Role& role, const Context&... context) {
  const PluginCall call{kind, role.component->name, "", Stage::build};
  auto made = plugin_call(call, [&] { return factory<FactoryT>(*role.component).make(role.config, context...); });
  if (!made) refuse("failed to build: its factory returned nothing", {kind, role.component->name, "", Stage::build});
  return made;
}

}  // namespace

std::int64_t parameter_count(QNetwork& network) {
  std::int64_t n = 0;
  for (const auto& p : network.parameters()) n += p.numel();
  return n;
}

std::unique_ptr<Environment> make_environment(const Plan& plan) {
  auto env = build<EnvironmentFactory>(Kind::environment, plan.env);
  const PluginCall spec{Kind::environment, plan.env.component->name, "", Stage::build};
  require(spec_violation(plugin_call(spec, [&]() -> const EnvSpec& { return env->spec(); })), spec);
  return env;
}

std::shared_ptr<QNetwork> make_network(const Plan& plan, const EnvSpec& spec) {
  auto network =
      build<NetworkFactory>(Kind::network, plan.network, NetworkContext{spec.observation.size(), spec.action.n});
  if (parameter_count(*network) == 0)
    refuse("has no parameters", {Kind::network, plan.network.component->name, "", Stage::build});
  return network;
}

std::shared_ptr<QNetwork> make_network(const Plan& plan) { return make_network(plan, make_environment(plan)->spec()); }

std::unique_ptr<ReplayBuffer> make_replay(const Plan& plan, const ReplayContext& context) {
  return build<ReplayFactory>(Kind::replay, plan.replay, context);
}

std::unique_ptr<Explorer> make_explorer(const Plan& plan, const ExplorerContext& context) {
  auto explorer = build<ExplorerFactory>(Kind::explorer, plan.explorer, context);
  const PluginCall name{Kind::explorer, plan.explorer.component->name, "value_name()", Stage::build};
  require(value_name_violation(plugin_call(name, [&] { return explorer->value_name(); })), name);
  return explorer;
}

}  // namespace rle::engine
