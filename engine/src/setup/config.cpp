#include "setup/config.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <set>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "errors.hpp"
#include "io/utf8.hpp"
#include "rle/environment.hpp"
#include "rle/error.hpp"
#include "rle/plugin.hpp"

namespace fs = std::filesystem;

namespace rle::engine {
namespace {

const std::vector<std::string> kTables = {"experiment", "env", "network", "replay", "explorer", "agent", "plugins"};

std::string origin_of(const toml::source_region& source) {
  std::string path = source.path ? *source.path : "<config>";
  if (path.rfind("--set", 0) == 0) return path;
  return path + ":" + std::to_string(source.begin.line) + ":" + std::to_string(source.begin.column);
}

BadInput error_at(const std::string& origin, const std::string& message) { return BadInput(origin + ": " + message); }

Value to_value(const toml::node& node, const std::string& where) {
  if (auto v = node.as_boolean()) return v->get();
  if (auto v = node.as_integer()) return v->get();
  if (auto v = node.as_floating_point()) return v->get();
  if (auto v = node.as_string()) return v->get();
  if (auto array = node.as_array()) {
    IntList list;
    for (const auto& item : *array) {
      if (!item.is_integer())
        throw error_at(origin_of(node.source()), where + ": only lists of integers are supported");
      list.push_back(item.as_integer()->get());
    }
    return list;
  }
  // A table reaches a plugin as its JSON text, a string (the python environment's kwargs): toml++
  // writes it (infinities and dates as strings), compacted to one line.
  if (auto table = node.as_table()) {
    std::ostringstream json;
    json << toml::json_formatter{*table};
    return nlohmann::json::parse(json.str()).dump();
  }
  throw error_at(origin_of(node.source()),
                 where + ": unsupported value (expected a boolean, number, string, list of integers or table)");
}

toml::table parse_file(const fs::path& file) {
  if (!fs::is_regular_file(file)) throw BadInput(file.string() + ": no such config file");
  try {
    return toml::parse_file(file.string());
  } catch (const toml::parse_error& e) {
    throw error_at(origin_of(e.source()), std::string(e.description()));
  }
}

// A table that names another plugin than the file it extends drops the keys it inherited for the
// old plugin: they belong to that plugin, and a same-named key of the new one must not inherit them.
void switch_plugin(std::map<std::string, Entry>& table, const Value& plugin, const std::string& table_name) {
  auto current = table.find("plugin");
  if (current == table.end() || current->second.value == plugin) return;
  const Keys engine_keys = table_name == "env" ? env_limits_table().keys() : Keys{};
  std::erase_if(table, [&](const auto& item) {
    return std::none_of(engine_keys.begin(), engine_keys.end(), [&](const Key& k) { return k.name() == item.first; });
  });
}

void merge_file(const fs::path& file, RawConfig& out, std::vector<fs::path>& stack) {
  const fs::path canonical = fs::weakly_canonical(file);
  if (std::find(stack.begin(), stack.end(), canonical) != stack.end())
    throw BadInput(file.string() + ": 'extends' forms a cycle");
  stack.push_back(canonical);
  toml::table doc = parse_file(file);

  if (auto* extends = doc.get("extends")) {
    auto base = extends->value<std::string>();
    if (!base) throw error_at(origin_of(extends->source()), "extends must be a string (a path to another config)");
    fs::path base_path = file.parent_path() / *base;
    if (!fs::is_regular_file(base_path))
      throw error_at(origin_of(extends->source()), "extends '" + *base + "': no such file");
    merge_file(base_path, out, stack);
  }

  std::vector<fs::path> paths;
  for (const auto& [key, node] : doc) {
    const std::string name(key.str());
    if (name == "extends") continue;
    const auto* table = node.as_table();
    if (!table) {
      throw error_at(origin_of(node.source()),
                     std::find(kTables.begin(), kTables.end(), name) != kTables.end()
                         ? "'" + name + "' must be a table ([" + name + "])"
                         : "unknown top-level key '" + name + "'" + did_you_mean(name, kTables));
    }
    if (std::find(kTables.begin(), kTables.end(), name) == kTables.end())
      throw error_at(origin_of(node.source()), "unknown table [" + name + "]" + did_you_mean(name, kTables));
    out.table_origins[name] = origin_of(node.source());
    if (name == "plugins") {
      for (const auto& [pkey, pnode] : *table) {
        if (pkey.str() != "paths")
          throw error_at(origin_of(pnode.source()),
                         "unknown key plugins." + std::string(pkey.str()) + did_you_mean(pkey.str(), {"paths"}));
        const auto* array = pnode.as_array();
        if (!array) throw error_at(origin_of(pnode.source()), "plugins.paths must be a list of strings");
        for (const auto& item : *array) {
          auto s = item.value<std::string>();
          if (!s) throw error_at(origin_of(item.source()), "plugins.paths must be a list of strings");
          paths.push_back(fs::absolute(file.parent_path() / *s).lexically_normal());
        }
      }
      continue;
    }
    auto& target = out.tables[name];
    if (const auto* plugin = table->get("plugin")) switch_plugin(target, to_value(*plugin, name + ".plugin"), name);
    for (const auto& [k, v] : *table) {
      const std::string key_name(k.str());
      target[key_name] = {to_value(v, name + "." + key_name), origin_of(v.source())};
    }
  }
  // The more specific file's paths come first.
  out.plugin_paths.insert(out.plugin_paths.begin(), paths.begin(), paths.end());
  stack.pop_back();
}

// Binds `given` against `keys`, reporting a ConfigError at the offending value's origin.
ConfigView bind_table(const std::string& table, const Keys& keys, const std::map<std::string, Entry>& given,
                      const RawConfig& config) {
  std::map<std::string, Value> values;
  for (const auto& [k, e] : given) values[k] = e.value;
  try {
    return ConfigView(table, keys, values);
  } catch (const ConfigError& e) {
    const std::string key = e.key().substr(e.key().find('.') + 1);
    auto it = given.find(key);
    const auto origin = it != given.end() ? it->second.origin : config.file.string();
    throw error_at(origin, e.what());
  }
}

std::vector<std::string> names_of(const Keys& keys) {
  std::vector<std::string> names;
  for (const auto& k : keys) names.push_back(k.name());
  return names;
}

}  // namespace

RawConfig load_config(const fs::path& file) {
  RawConfig config;
  config.file = file;
  std::vector<fs::path> stack;
  merge_file(file, config, stack);
  return config;
}

void set_value(RawConfig& config, const std::string& table, const std::string& key, Value value, std::string origin) {
  config.tables[table][key] = {std::move(value), std::move(origin)};
}

void apply_override(RawConfig& config, std::string_view assignment) {
  if (!is_utf8(assignment)) throw BadInput("--set: the assignment is not valid UTF-8");
  const std::string origin = "--set " + std::string(assignment);
  const auto eq = assignment.find('=');
  const auto dot = assignment.substr(0, eq).find('.');
  if (eq == std::string_view::npos || dot == std::string_view::npos || dot == 0 || dot + 1 == eq)
    throw BadInput(origin + ": expected table.key=value");
  const std::string table(assignment.substr(0, dot)), key(assignment.substr(dot + 1, eq - dot - 1));
  const std::string text(assignment.substr(eq + 1));
  if (std::find(kTables.begin(), kTables.end(), table) == kTables.end())
    throw BadInput(origin + ": unknown table [" + table + "]" + did_you_mean(table, kTables));
  if (table == "plugins") throw BadInput(origin + ": use --plugin-path to add plugin directories");
  Value value = text;
  try {
    toml::table parsed = toml::parse("v = " + text, origin);
    value = to_value(*parsed.get("v"), table + "." + key);
  } catch (const toml::parse_error&) {
    // Not a TOML value: a bare word such as --set env.plugin=acrobot is a string.
  }
  if (key == "plugin") switch_plugin(config.tables[table], value, table);
  set_value(config, table, key, std::move(value), origin);
}

ExperimentConfig Plan::experiment_config() const { return experiment_table().read(experiment); }
AgentConfig Plan::agent_config() const { return agent_table().read(agent); }

std::string Plan::name() const {
  const std::string n = experiment_config().name;
  return n.empty() ? config_file.stem().string() : n;
}

std::string Plan::label() const {
  const std::string l = experiment_config().label;
  return l.empty() ? name() : l;
}

std::uint64_t Plan::seed() const { return static_cast<std::uint64_t>(experiment_config().seed); }

std::int64_t Plan::time_limit(const EnvSpec& spec) const {
  const auto limit = env_limits_table().read(env_engine).max_episode_steps;
  return limit > 0 ? limit : spec.max_episode_steps;
}

namespace {

const std::map<std::string, Entry>& table_of(const RawConfig& config, const std::string& name) {
  static const std::map<std::string, Entry> empty;
  auto it = config.tables.find(name);
  return it == config.tables.end() ? empty : it->second;
}

// The name is a directory under --out (which --overwrite may replace): one plain path component.
void check_run_name(const Plan& plan, const RawConfig& config) {
  const std::string name = plan.name();
  if (!name.empty() && name != "." && name != ".." && name.find('/') == std::string::npos &&
      std::none_of(name.begin(), name.end(), [](char c) { return static_cast<unsigned char>(c) < 0x20 || c == 0x7f; }))
    return;
  const auto& experiment = table_of(config, "experiment");
  const auto it = experiment.find("name");
  throw error_at(it != experiment.end() ? it->second.origin : config.file.string(),
                 "experiment.name " + rle::to_toml(Value(name)) +
                     " must be a plain directory name (no '/', no control characters, not '.' or '..')");
}

// The component a role's table names (or the role's default), located at its `plugin` value.
const Component& component_of(const RoleTable& role, const RawConfig& config, const Registry& registry) {
  const auto& given = table_of(config, role.table);
  auto plugin_entry = given.find("plugin");
  std::string plugin_name = role.default_plugin ? role.default_plugin : "";
  std::string origin =
      config.table_origins.count(role.table) ? config.table_origins.at(role.table) : config.file.string();
  if (plugin_entry != given.end()) {
    origin = plugin_entry->second.origin;
    const auto* s = std::get_if<std::string>(&plugin_entry->second.value);
    if (!s) throw error_at(origin, std::string(role.table) + ".plugin must be a string");
    plugin_name = *s;
  } else if (!role.default_plugin) {
    throw error_at(origin, "[" + std::string(role.table) + "] needs plugin = \"...\" (an " +
                               std::string(kind_name(role.kind)) + " plugin)");
  }
  try {
    return registry.find(role.kind, plugin_name);
  } catch (const PluginError& e) {
    throw error_at(origin, std::string(role.table) + ".plugin: " + e.what());
  }
}

// Binds a role's table: the plugin's keys to the component, and in [env] the engine's time limit.
void bind_role(const RoleTable& role, const RawConfig& config, const Registry& registry, Plan& plan) {
  const Component& component = component_of(role, config, registry);
  const Keys plugin_keys = keys_of(component);
  const Keys engine_keys = role.kind == Kind::environment ? env_limits_table().keys() : Keys{};
  std::map<std::string, Entry> for_plugin, for_engine;
  std::vector<std::string> known = names_of(plugin_keys);
  for (const auto& n : names_of(engine_keys)) known.push_back(n);
  for (const auto& [k, e] : table_of(config, role.table)) {
    if (k == "plugin") continue;
    if (std::find(known.begin(), known.end(), k) == known.end())
      throw error_at(e.origin, "unknown key " + std::string(role.table) + "." + k + " for " +
                                   std::string(kind_name(role.kind)) + " plugin '" + component.name + "'" +
                                   did_you_mean(k, known));
    const bool engine_key =
        std::any_of(engine_keys.begin(), engine_keys.end(), [&name = k](const Key& key) { return key.name() == name; });
    (engine_key ? for_engine : for_plugin)[k] = e;
  }
  Role bound{&component, bind_table(role.table, plugin_keys, for_plugin, config)};
  switch (role.kind) {
    case Kind::environment:
      plan.env = std::move(bound);
      plan.env_engine = bind_table("env", engine_keys, for_engine, config);
      break;
    case Kind::network: plan.network = std::move(bound); break;
    case Kind::replay: plan.replay = std::move(bound); break;
    case Kind::explorer: plan.explorer = std::move(bound); break;
  }
}

}  // namespace

const RoleTable& role_table(Kind kind) {
  for (const auto& role : kRoleTables)
    if (role.kind == kind) return role;
  throw std::logic_error("no role for kind " + std::string(kind_name(kind)));
}

Plan resolve(const RawConfig& config, const Registry& registry) {
  Plan plan;
  plan.config_file = config.file;
  plan.plugin_paths = config.plugin_paths;
  for (const auto& [name, entries] : config.tables)
    for (const auto& [key, entry] : entries) plan.origins[name + "." + key] = entry.origin;
  plan.experiment = bind_table("experiment", experiment_table().keys(), table_of(config, "experiment"), config);
  plan.agent = bind_table("agent", agent_table().keys(), table_of(config, "agent"), config);
  check_run_name(plan, config);
  for (const auto& role : kRoleTables) bind_role(role, config, registry, plan);
  return plan;
}

void Plan::rethrow_located(const ConfigError& error) const {
  auto it = origins.find(error.key());
  throw error_at(it != origins.end() ? it->second : config_file.string(), error.what());
}

std::string Plan::to_toml(std::int64_t max_episode_steps) const {
  std::string out =
      "# Resolved by rle " RLE_SDK_VERSION " from " + config_file.string() + ": every key, defaults included.\n";
  using Values = std::vector<std::pair<std::string, Value>>;
  auto table = [&](const std::string& name, const Role* role, const std::vector<Values>& parts) {
    out += "\n[" + name + "]\n";
    if (role) out += "plugin = " + rle::to_toml(Value(role->component->name)) + "\n";
    for (const auto& values : parts)
      for (const auto& [k, v] : values) out += k + " = " + rle::to_toml(v) + "\n";
  };
  // What the defaults resolved to: the run's name, the environment's time limit.
  ExperimentConfig resolved = experiment_config();
  resolved.name = name();
  table("experiment", nullptr, {experiment_table().values(resolved)});
  table("env", &env, {env_limits_table().values(EnvLimits{max_episode_steps}), env.config.values()});
  table("network", &network, {network.config.values()});
  table("replay", &replay, {replay.config.values()});
  table("explorer", &explorer, {explorer.config.values()});
  table("agent", nullptr, {agent.values()});
  if (!plugin_paths.empty()) {
    out += "\n[plugins]\npaths = [";
    for (std::size_t i = 0; i < plugin_paths.size(); ++i)
      out += (i ? ", " : "") + rle::to_toml(Value(plugin_paths[i].string()));
    out += "]\n";
  }
  return out;
}

}  // namespace rle::engine
