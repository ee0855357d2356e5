// The plugin ABI. A plugin is a shared library exporting one C function, `rle_plugin_manifest`,
// that returns a plain, versioned manifest. The engine reads `abi_version` first and the
// fingerprint second, and only then touches the C++ factories behind `factory`.
//
//   RLE_PLUGIN("cartpole", "1.0.0",
//              rle::environment<CartPole>("cartpole", "1.0.0", "CartPole-v1 (Gymnasium)"))
#pragma once

#include <cstdint>
#include <vector>

#include "rle/config.hpp"
#include "rle/error.hpp"
#include "rle/version.hpp"

// Bumped whenever a manifest, factory or interface layout changes.
#define RLE_ABI_VERSION 3u

#define RLE_STRINGIFY_(x) #x
#define RLE_STRINGIFY(x) RLE_STRINGIFY_(x)
#if defined(__clang__)
#define RLE_COMPILER "clang-" RLE_STRINGIFY(__clang_major__)
#elif defined(__GNUC__)
#define RLE_COMPILER "gcc-" RLE_STRINGIFY(__GNUC__)
#else
#error "rle plugins are built with GCC or Clang"
#endif
// What must match between the engine and a plugin for C++ objects to cross between them.
#define RLE_BUILD_FINGERPRINT \
  RLE_COMPILER ";cxx11abi-" RLE_STRINGIFY(_GLIBCXX_USE_CXX11_ABI) ";torch-" RLE_TORCH_VERSION ";sdk-" RLE_SDK_VERSION

#define RLE_EXPORT extern "C" __attribute__((visibility("default")))

namespace rle {
// What a component is. The manifest holds it as a plain number (rle_component::kind), which the
// engine checks before it converts it.
enum class Kind : std::uint32_t { environment = 1, network = 2, replay = 3, explorer = 4 };
}  // namespace rle

extern "C" {

// SDK 0.1's names of the kinds, each equal to its rle::Kind: kept, deprecated, so that plugins
// written against 0.1 still compile (CHANGELOG.md: deprecated names stay at least until the next
// major version).
enum rle_kind : std::uint32_t {
  RLE_KIND_ENVIRONMENT [[deprecated("use rle::Kind::environment")]] = 1,
  RLE_KIND_NETWORK [[deprecated("use rle::Kind::network")]] = 2,
  RLE_KIND_REPLAY [[deprecated("use rle::Kind::replay")]] = 3,
  RLE_KIND_EXPLORER [[deprecated("use rle::Kind::explorer")]] = 4,
};

struct rle_component {
  std::uint32_t kind;  // an rle::Kind
  const char* name;    // what a config's `plugin = "..."` names
  const char* version;
  const char* description;  // one line
  const void* factory;      // rle::Factory<...> of the kind; used only after the checks pass
};

struct rle_manifest {
  std::uint32_t abi_version;  // RLE_ABI_VERSION; must stay the first member
  const char* fingerprint;    // RLE_BUILD_FINGERPRINT
  const char* plugin_name;
  const char* plugin_version;
  std::uint32_t component_count;
  const rle_component* components;
};

// The one entry point; declared here so that a definition with another signature fails to compile.
RLE_EXPORT const rle_manifest* rle_plugin_manifest(void);

}  // extern "C"

#define RLE_ENTRY_POINT "rle_plugin_manifest"

// Defines the entry point. It only returns constant data, so the engine checks the manifest before
// it runs any other code of the plugin (a factory). Loading the library does run its static
// initializers, and those of the libraries it links, as any dlopen does: keep them trivial.
#define RLE_PLUGIN(NAME, VERSION, ...)                                                 \
  RLE_EXPORT const rle_manifest* rle_plugin_manifest(void) {                           \
    static constexpr rle_component components[] = {__VA_ARGS__};                       \
    static constexpr rle_manifest manifest{RLE_ABI_VERSION,                            \
                                           RLE_BUILD_FINGERPRINT,                      \
                                           NAME,                                       \
                                           VERSION,                                    \
                                           sizeof(components) / sizeof(components[0]), \
                                           components};                                \
    return &manifest;                                                                  \
  }

namespace rle {

// What every component's factory starts with: its declared config keys. `rle_component::factory`
// points at this base, so the engine can read any component's keys without knowing its kind.
struct ComponentFactory {
  Keys (*keys)();
};

// How a plugin builds one component of a kind: keys, and a constructor taking the bound view.
template <class Made, class... Context>
struct Factory : ComponentFactory {
  Made (*make)(const ConfigView& config, const Context&... context);
};

// The factory of component class Impl (static Keys keys(); Impl(const ConfigView&, const Context&...)),
// made as the smart pointer `Made` of its interface. Constant data: no code runs at load time.
template <class Made, class Impl, class... Context>
inline constexpr Factory<Made, Context...> factory_of{
    {&Impl::keys},
    [](const ConfigView& config, const Context&... context) -> Made { return Made(new Impl(config, context...)); }};

// The manifest entry of a component of `kind` built by factory_of<...>.
template <class Made, class Impl, class... Context>
constexpr rle_component component(Kind kind, const char* name, const char* version, const char* description) {
  return {static_cast<std::uint32_t>(kind), name, version, description,
          static_cast<const ComponentFactory*>(&factory_of<Made, Impl, Context...>)};
}

// SDK 0.1's form, with a kind of rle_kind (deprecated).
template <class Made, class Impl, class... Context>
[[deprecated("pass an rle::Kind")]] constexpr rle_component component(rle_kind kind, const char* name,
                                                                      const char* version, const char* description) {
  return component<Made, Impl, Context...>(static_cast<Kind>(kind), name, version, description);
}

}  // namespace rle
