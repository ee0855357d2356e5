// Environments of any environment plugin, built and stepped as the engine builds and steps them:
// a plan resolved from a name and keys (so unknown keys and bad values fail as in a config), the
// spec checked, every call through the plugin boundary, every observation and reward validated,
// and the engine's time limit applied as Gymnasium's TimeLimit does.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "contracts/checked_environment.hpp"
#include "rle/config.hpp"
#include "rle/environment.hpp"
#include "setup/config.hpp"

namespace rle::python {

struct EnvRequest {
  std::string name;                                // the environment plugin
  std::map<std::string, Value> keys;               // its [env] keys, max_episode_steps included
  std::vector<std::filesystem::path> plugin_path;  // searched before RLE_PLUGIN_PATH
  std::filesystem::path own_plugins;               // the module's own plugin directory, searched last
  bool time_limit = true;                          // false: never truncated (a TimeLimit wrapper does it)
};

// The plan of an environment alone (the other roles at their defaults).
engine::Plan environment_plan(const EnvRequest& request);
// The name of every environment plugin on the search path, sorted.
std::vector<std::string> environment_names(const EnvRequest& search);

struct Transition {
  std::span<const float> observation;
  double reward = 0;
  bool terminated = false, truncated = false;
};

// One environment and its episode's step count.
class Stepper {
 public:
  explicit Stepper(const engine::Plan& plan, bool time_limit);
  const EnvSpec& spec() const { return env_.spec(); }
  std::int64_t time_limit() const { return limit_; }
  const Environment& environment() const { return env_.plugin(); }
  const std::string& name() const { return env_.name(); }

  std::span<const float> reset(std::optional<std::uint64_t> seed);
  // BadInput for an action outside the action space or a step before the first reset.
  Transition step(std::int64_t action);

 private:
  engine::CheckedEnvironment env_;
  std::int64_t limit_ = 0, elapsed_ = 0;
  bool reset_ = false;
};

}  // namespace rle::python
