// Building components from the real plugin files, through the engine's registry.
#pragma once

#include <memory>

#include "setup/registry.hpp"
#include "rle/environment.hpp"

namespace rle::test {

inline const engine::Registry& registry() {
  static const engine::Registry r({RLE_TEST_PLUGIN_DIR});
  return r;
}

inline std::unique_ptr<Environment> make_env(const std::string& name, const std::map<std::string, Value>& config = {}) {
  const auto& component = registry().find(engine::Kind::environment, name);
  ConfigView view("env", component.factory->keys(), config);
  return engine::factory<EnvironmentFactory>(component).make(view);
}

}  // namespace rle::test
