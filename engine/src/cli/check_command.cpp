// engine check: the conformance run of a plugin's components (check/check.hpp).
#include <filesystem>
#include <iostream>
#include <memory>

#include <fmt/format.h>

#include "check/check.hpp"
#include "cli/command_line.hpp"
#include "cli/commands.hpp"
#include "errors.hpp"
#include "setup/config.hpp"
#include "setup/registry.hpp"

namespace fs = std::filesystem;

namespace rle::engine::cli {
namespace {

struct CheckOptions {
  std::vector<std::string> target;  // NAME or FILE.so
  std::optional<std::string> config;
  std::vector<std::string> sets;
  std::vector<fs::path> plugin_paths;
};

// What a check without --config trains with: each role's default, and CartPole for the environment
// (which a config must name).
const char* check_plugin(const RoleTable& role) { return role.default_plugin ? role.default_plugin : "cartpole"; }

RawConfig base_config(const CheckOptions& o) {
  if (o.config) return load_config(*o.config);
  RawConfig raw;
  raw.file = "engine check";
  for (const auto& role : kRoleTables)
    raw.tables[role.table]["plugin"] = {std::string(check_plugin(role)), "engine check"};
  return raw;
}

// The config of `component`'s check: its role's table from the config when that names it, else
// a table naming only it; then the --set overrides.
Plan plan_for(const Component& component, const CheckOptions& o, const Registry& registry) {
  RawConfig raw = base_config(o);
  auto& table = raw.tables[role_table(component.kind).table];
  const auto named = table.find("plugin");
  if (named == table.end() || named->second.value != Value(component.name))
    table = {{"plugin", {component.name, "engine check"}}};
  for (const auto& s : o.sets) apply_override(raw, s);
  return resolve(raw, registry);
}

void check_component(const Plan& plan, Kind kind, Checklist& checks) {
  switch (kind) {
    case Kind::environment: return check_environment(plan, checks);
    case Kind::network: return check_network(plan, checks);
    case Kind::replay: return check_replay(plan, checks);
    case Kind::explorer: return check_explorer(plan, checks);
  }
}

// The components TARGET names: every one of a plugin file, or those of a name.
std::vector<const Component*> targets(const std::string& target, const Registry& registry) {
  std::vector<const Component*> found;
  if (fs::is_regular_file(target)) {
    const fs::path file = fs::weakly_canonical(target);
    for (const auto& c : registry.components())
      if (fs::weakly_canonical(c.file) == file) found.push_back(&c);
    if (found.empty()) throw PluginError(target + ": the plugin file provides no components");
    return found;
  }
  found = registry.find_any_kind(target);
  if (found.empty()) {
    std::vector<std::string> names;
    for (const auto& c : registry.components()) names.push_back(c.name);
    throw PluginError("unknown plugin '" + target + "'" + did_you_mean(target, names));
  }
  return found;
}

int check(const CheckOptions& o) {
  if (o.target.size() != 1) throw BadInput("engine check: expected one NAME or plugin FILE; see engine check --help");
  const std::string& target = o.target[0];
  std::vector<fs::path> paths = o.plugin_paths;
  if (fs::is_regular_file(target)) paths.insert(paths.begin(), target);
  const std::vector<fs::path> config_paths = o.config ? load_config(*o.config).plugin_paths : std::vector<fs::path>{};
  Registry registry(plugin_search_path(paths, config_paths));
  registry.require_no_rejected();
  int failed = 0;
  for (const Component* c : targets(target, registry)) {
    const Plan plan = plan_for(*c, o, registry);
    const std::string who = fmt::format("{} plugin '{}'", kind_name(c->kind), c->name);
    std::cout << fmt::format("{} {} (plugin {} {}, {})\n", who, c->version, c->plugin, c->plugin_version,
                             c->file.string());
    Checklist checks(std::cout);
    try {
      check_component(plan, c->kind, checks);
    } catch (const ConfigError& e) {
      plan.rethrow_located(e);
    }
    std::cout << fmt::format("{}: {}\n", who, checks.summary());
    failed += checks.failed();
  }
  return failed > 0 ? 1 : 0;
}

}  // namespace

void add_check_command(CommandLine& cli) {
  auto o = std::make_shared<CheckOptions>();
  CLI::App& command =
      cli.add("check", "check that a plugin keeps the SDK's contracts (NAME or FILE.so)",
              R"(Runs the conformance checks of every component TARGET names (a component name, or a plugin
file: all its components), one line per property: PASS, WARN, SKIP, INFO or FAIL with the reason,
then a summary. docs/plugins.md lists the properties of each kind. The component is built from
--config's table for its role when that names it, else with its defaults, and --set overrides
apply; the config's other roles give the context (without --config: cartpole, mlp, uniform,
epsilon_greedy). Exit 0 if nothing failed, 1 if a property failed, 2 for bad input.)",
              o, check);
  add_positionals(command, o->target, "TARGET");
  command.add_option("--config", o->config, "the config whose tables build the component and its context")
      ->type_name("FILE");
  add_sets(command, o->sets);
  add_plugin_path(command, o->plugin_paths);
}

}  // namespace rle::engine::cli
