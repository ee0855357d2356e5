// Environments written in Python: any object with Gymnasium's API, hosted by CPython
// (host.cpp). This file is the plugin, and it links no Python, so that it loads both into the
// engine and into a Python process (rle.make("python", ...)), whose interpreter is then the one
// used: where the process has no Python yet, it makes libpython's symbols global first; then it
// opens the host, python/rle_python_host.so beside it, which needs those symbols.
#include <dlfcn.h>

#include <filesystem>
#include <memory>
#include <string>

#include "rle/environment.hpp"

namespace {

using HostMake = rle::Environment* (*)(const rle::ConfigView&);

HostMake load_host() {
  if (!dlsym(RTLD_DEFAULT, "Py_IsInitialized") && !dlopen(RLE_LIBPYTHON, RTLD_NOW | RTLD_GLOBAL))
    throw rle::EnvironmentError(std::string("cannot load ") + RLE_LIBPYTHON + ": " + dlerror());
  Dl_info self{};
  dladdr(reinterpret_cast<void*>(&load_host), &self);
  const auto host = std::filesystem::path(self.dli_fname).parent_path() / "python" / "rle_python_host.so";
  void* library = dlopen(host.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!library) throw rle::EnvironmentError("cannot load " + host.string() + ": " + dlerror());
  auto make = reinterpret_cast<HostMake>(dlsym(library, "rle_python_host_make"));
  if (!make) throw rle::EnvironmentError(host.string() + " has no rle_python_host_make");
  return make;  // never closed, as plugins are never unloaded
}

// What the engine holds: the host's environment, every call passed on.
class Python final : public rle::Environment {
 public:
  static rle::Keys keys() {
    return {
        rle::Key("entry_point", std::string(),
                 "the environment's class or factory, \"module:name\", called with kwargs"),
        rle::Key("id", std::string(),
                 "a Gymnasium id, made with gymnasium.make(id, **kwargs) (instead of entry_point)"),
        rle::Key("kwargs", std::string("{}"), "the keyword arguments: a table (or its JSON text, a string)"),
        rle::Key("python_path", std::string(), "a directory put first on Python's sys.path"),
        rle::Key("render", false, "frames through render_mode=\"rgb_array\" (the object must support it)"),
    };
  }

  explicit Python(const rle::ConfigView& config) {
    static const HostMake make = load_host();
    env_.reset(make(config));
  }

  const rle::EnvSpec& spec() const override { return env_->spec(); }
  std::span<const float> reset(std::optional<std::uint64_t> seed) override { return env_->reset(seed); }
  rle::Step step(std::int64_t action) override { return env_->step(action); }
  void render(rle::Canvas& canvas) const override { env_->render(canvas); }

 private:
  std::unique_ptr<rle::Environment> env_;
};

}  // namespace

RLE_PLUGIN(
    "python", "0.1.0",
    rle::environment<Python>("python", "0.1.0",
                             "any Python object with Gymnasium's API (env.entry_point or env.id), through CPython"))
