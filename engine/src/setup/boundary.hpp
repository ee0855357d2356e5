// The plugin boundary: every call from the engine into a plugin goes through plugin_call(), so
// that whatever a plugin throws, of any type, leaves it as one engine error naming the plugin and
// what it was asked to do (errors.hpp): BadInput (exit 2) while it is being built or restored,
// RunFailure (exit 1) once a run has started. Never std::terminate.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <utility>

#include "rle/plugin.hpp"

namespace rle::engine {

using rle::Kind;

enum class Stage { build, run };

struct PluginCall {
  Kind kind;  // its name in messages: kind_name() (setup/registry.hpp)
  const std::string& plugin;
  std::string_view what;  // "step()", "sample()", ... ("" for a factory)
  Stage stage = Stage::run;
  std::int64_t step = 0;  // the environment step being taken, for the message; 0: none
};

// Inside a catch block: rethrows the exception in flight as the engine error of `call`. The
// engine's own errors (an inner boundary's, a validator's) pass unchanged, and so does a
// ConfigError while building, which the caller locates at its value in the config. A
// std::exception keeps the first line of its message.
[[noreturn]] void rethrow_from_plugin(const PluginCall& call);

template <class F>
decltype(auto) plugin_call(const PluginCall& call, F&& f) {
  try {
    return std::forward<F>(f)();
  } catch (...) {
    rethrow_from_plugin(call);
  }
}

// The message prefix naming a plugin and its call, as the boundary and the validators word it:
// "step 12: replay plugin 'uniform' sample()".
std::string describe(const PluginCall& call);

}  // namespace rle::engine
