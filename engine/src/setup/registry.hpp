// Plugin discovery and loading. Every shared library on the search path is opened, its manifest
// checked (ABI version, then build fingerprint) and its components indexed by kind and name.
// Libraries are never unloaded: components and the objects they made may outlive any scope.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "rle/config.hpp"
#include "rle/plugin.hpp"

namespace rle::engine {

using rle::Kind;                        // the SDK's, so that a plugin and the engine cannot count kinds differently
std::string_view kind_name(Kind kind);  // "environment", "network", ...

struct Component {
  Kind kind;
  std::string name, version, description;
  std::string plugin, plugin_version;
  std::filesystem::path file;
  const ComponentFactory* factory;  // points at the kind's Factory<...>
};

struct Rejected {
  std::filesystem::path file;
  std::string reason;
};

// Where plugins are looked for, in order: --plugin-path entries, RLE_PLUGIN_PATH, the config's
// [plugins] paths, then the plugins installed next to the engine (../lib/rle/plugins).
std::vector<std::filesystem::path> plugin_search_path(const std::vector<std::filesystem::path>& cli_paths,
                                                      const std::vector<std::filesystem::path>& config_paths);

// The component's factory as its kind's type, e.g. factory<EnvironmentFactory>(component).
template <class FactoryT>
const FactoryT& factory(const Component& component) {
  return *static_cast<const FactoryT*>(component.factory);
}

// The keys a component declares, asked through the plugin boundary (BadInput naming it if keys()
// throws).
Keys keys_of(const Component& component);

class Registry {
 public:
  // Loads every *.so under the given directories (or the given files), in order.
  explicit Registry(const std::vector<std::filesystem::path>& search_path);

  const std::vector<Component>& components() const { return components_; }
  const std::vector<Rejected>& rejected() const { return rejected_; }
  // Throws PluginError, naming the first rejected file, if any file on the search path was rejected.
  void require_no_rejected() const;
  // Throws PluginError for an unknown name (with the available names and a "did you mean") or a
  // name that two files provide.
  const Component& find(Kind kind, std::string_view name) const;
  std::vector<const Component*> find_any_kind(std::string_view name) const;

 private:
  void load(const std::filesystem::path& file);

  std::vector<Component> components_;
  std::vector<Rejected> rejected_;
};

}  // namespace rle::engine
