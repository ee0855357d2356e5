// engine plugins: what the plugin search path holds.
#include <algorithm>
#include <iostream>
#include <memory>

#include <fmt/format.h>

#include "cli/command_line.hpp"
#include "cli/commands.hpp"
#include "contracts/components.hpp"
#include "errors.hpp"
#include "setup/registry.hpp"

namespace fs = std::filesystem;

namespace rle::engine::cli {
namespace {

struct PluginsOptions {
  std::optional<std::string> describe;
  std::vector<fs::path> plugin_paths;
};

void describe(const Registry& registry, const std::string& name) {
  auto found = registry.find_any_kind(name);
  if (found.empty()) {
    std::vector<std::string> names;
    for (const auto& c : registry.components()) names.push_back(c.name);
    throw PluginError("unknown plugin '" + name + "'" + did_you_mean(name, names));
  }
  for (const Component* c : found) {
    std::cout << fmt::format("{} plugin '{}' {}: {}\n  file: {} (plugin {} {})\n", kind_name(c->kind), c->name,
                             c->version, c->description, c->file.string(), c->plugin, c->plugin_version);
    const Keys keys = keys_of(*c);
    std::cout << (keys.empty() ? "  keys: none\n" : "  keys:\n");
    for (const auto& k : keys) {
      const std::string constraint = k.constraint();
      std::cout << fmt::format("    {} = {}\n        {}{}\n", k.name(), to_toml(k.default_value()), k.doc(),
                               constraint.empty() ? "" : " (" + constraint + ")");
    }
  }
}

int plugins(const PluginsOptions& o) {
  Registry registry(plugin_search_path(o.plugin_paths, {}));
  if (o.describe) {
    describe(registry, *o.describe);
    return 0;
  }
  std::size_t name_width = 16;
  for (const auto& c : registry.components()) name_width = std::max(name_width, c.name.size() + 1);
  auto row = [&](std::string_view kind, std::string_view name, std::string_view version, std::string_view file) {
    std::cout << fmt::format("{:<12} {:<{}} {:<9} {}\n", kind, name, name_width, version, file);
  };
  std::cout << versions() << "\n\n";
  row("KIND", "NAME", "VERSION", "FILE");
  for (const auto& c : registry.components()) row(kind_name(c.kind), c.name, c.version, c.file.string());
  if (!registry.rejected().empty()) {
    std::cout << "\nrejected:\n";
    for (const auto& r : registry.rejected()) std::cout << "  " << r.file.string() << ": " << r.reason << "\n";
  }
  return 0;
}

}  // namespace

void add_plugins_command(CommandLine& cli) {
  auto o = std::make_shared<PluginsOptions>();
  CLI::App& command =
      cli.add("plugins", "list the plugins found (and files rejected), or --describe NAME",
              R"(Lists every component found on the plugin search path (kind, name, version, file) and every
file that was rejected, with the reason. Search order: --plugin-path, $RLE_PLUGIN_PATH
(colon-separated), then the plugins installed with the engine.)",
              o, plugins);
  command.add_option("--describe", o->describe, "show NAME's description and declared config keys with defaults")
      ->type_name("NAME");
  add_plugin_path(command, o->plugin_paths);
}

}  // namespace rle::engine::cli
