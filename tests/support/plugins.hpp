// Building components from the real plugin files, through the engine's registry.
#pragma once

#include <memory>

#include "rle/environment.hpp"
#include "setup/registry.hpp"

namespace rle::test {

inline const engine::Registry& registry() {
  static const engine::Registry r({RLE_TEST_PLUGIN_DIR});
  return r;
}

// A component of the registry built with `config` (and its kind's context arguments).
template <class FactoryT, class... Context>
auto make(engine::Kind kind, const std::string& name, const std::map<std::string, Value>& config,
          const Context&... context) {
  const auto& component = registry().find(kind, name);
  return engine::factory<FactoryT>(component).make(ConfigView(name, component.factory->keys(), config), context...);
}

inline std::unique_ptr<Environment> make_env(const std::string& name, const std::map<std::string, Value>& config = {}) {
  const auto& component = registry().find(engine::Kind::environment, name);
  ConfigView view("env", component.factory->keys(), config);
  return engine::factory<EnvironmentFactory>(component).make(view);
}

}  // namespace rle::test
