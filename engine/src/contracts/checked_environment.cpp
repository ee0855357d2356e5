#include "contracts/checked_environment.hpp"

#include "contracts/validate.hpp"
#include "setup/boundary.hpp"

namespace rle::engine {

namespace {
std::string call_name(std::string_view call, std::string_view context) {
  return context.empty() ? std::string(call) : std::string(call) + " " + std::string(context);
}
}  // namespace

CheckedEnvironment::CheckedEnvironment(std::unique_ptr<Environment> env, std::string name, std::string_view context)
    : CheckedEnvironment(*env, std::move(name), context) {
  owned_ = std::move(env);
}

CheckedEnvironment::CheckedEnvironment(Environment& env, std::string name, std::string_view context)
    : env_(&env),
      name_(std::move(name)),
      reset_call_(call_name("reset()", context)),
      step_call_(call_name("step()", context)),
      spec_(plugin_call({Kind::environment, name_, "spec()"}, [&]() -> const EnvSpec& { return env.spec(); })) {}

std::span<const float> CheckedEnvironment::reset(std::optional<std::uint64_t> seed, std::int64_t at_step) {
  const PluginCall call{Kind::environment, name_, reset_call_, Stage::run, at_step};
  const auto obs = plugin_call(call, [&] { return env_->reset(seed); });
  require(observation_violation(obs, spec_.observation.size()), call);
  return obs;
}

Step CheckedEnvironment::step(std::int64_t action, std::int64_t at_step) {
  const PluginCall call{Kind::environment, name_, step_call_, Stage::run, at_step};
  const Step s = plugin_call(call, [&] { return env_->step(action); });
  require(observation_violation(s.observation, spec_.observation.size()), call);
  require(reward_violation(s.reward), call);
  return s;
}

}  // namespace rle::engine
