// Experiment configs: TOML files, one table per role, `extends` for ablations, `--set` overrides.
// load_config() reads and merges files into plain values that remember where they came from;
// resolve() binds every table against the keys the engine and the chosen plugins declare.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "rle/config.hpp"
#include "setup/engine_tables.hpp"
#include "setup/registry.hpp"

namespace rle {
struct EnvSpec;
}  // namespace rle

namespace rle::engine {

struct Entry {
  Value value;
  std::string origin;  // "file:line:column" or "--set table.key"
};

struct RawConfig {
  std::filesystem::path file;
  std::map<std::string, std::map<std::string, Entry>> tables;
  std::map<std::string, std::string> table_origins;
  std::vector<std::filesystem::path> plugin_paths;  // [plugins] paths, absolute
};

// Reads `file` and the files it extends; throws BadInput naming the file, line and column.
RawConfig load_config(const std::filesystem::path& file);
// Applies "table.key=value"; the value is parsed as TOML, or taken as a string if it is not TOML.
void apply_override(RawConfig& config, std::string_view assignment);
void set_value(RawConfig& config, const std::string& table, const std::string& key, Value value, std::string origin);

// The config table of each kind's role and the plugin it defaults to (nullptr: the table must name
// one), in the order roles are bound.
struct RoleTable {
  Kind kind;
  const char* table;
  const char* default_plugin;
};
inline constexpr RoleTable kRoleTables[] = {{Kind::environment, "env", nullptr},
                                            {Kind::network, "network", "mlp"},
                                            {Kind::replay, "replay", "uniform"},
                                            {Kind::explorer, "explorer", "epsilon_greedy"}};
const RoleTable& role_table(Kind kind);

// One role's component and its bound config.
struct Role {
  const Component* component = nullptr;
  ConfigView config;
};

struct Plan {
  std::filesystem::path config_file;
  std::vector<std::filesystem::path> plugin_paths;
  ConfigView experiment, agent, env_engine;
  Role env, network, replay, explorer;
  std::map<std::string, std::string> origins;  // "table.key" -> where its value was set

  ExperimentConfig experiment_config() const;
  AgentConfig agent_config() const;
  std::string name() const;
  // The experiment the run belongs to when runs are compared: experiment.label, else the name.
  std::string label() const;
  std::uint64_t seed() const;
  // The episode step limit: env.max_episode_steps, or the environment's own default when it is 0.
  std::int64_t time_limit(const EnvSpec& spec) const;
  // The fully resolved config, every key with its value, loadable by `engine run`.
  std::string to_toml(std::int64_t max_episode_steps) const;
  // A ConfigError raised while building a component, re-raised at its value's origin.
  [[noreturn]] void rethrow_located(const ConfigError& error) const;
};

// Validates every table of `config` against the registry's components; throws BadInput with
// the origin of the offending value.
Plan resolve(const RawConfig& config, const Registry& registry);

}  // namespace rle::engine
