// libFuzzer target: arbitrary bytes as a TOML config file, through the engine's real path
// (load_config, apply_override, resolve against the built plugins, Plan::to_toml).
//
// Input: the bytes are the config file, with two conventions that keep a seed a valid TOML file:
//   - a line starting with "#@set " is removed from the file; the rest of the line is applied as
//     `--set` (apply_override), in order, after load_config;
//   - the bytes after the first line "#@other" go to other.toml beside the config, which the
//     config may `extends = "other.toml"` (and other.toml may extend the config: a cycle).
// The config lives in a private copy of configs/ (in /dev/shm), so `extends = "base/cartpole.toml"`
// and the shipped configs work as they are.
//
// Expected failures are exceptions derived from std::exception (rle::Error, ...). A finding is a
// crash, a sanitizer report, any other exception, or a broken invariant (reported with abort()):
//   - a resolved config is loadable and resolves to the same config (the README's run directory: config.toml "is the
//     fully resolved config ... `engine run` accepts it as is");
//   - the environment a resolved config names builds from its bound values, resets and steps.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "fuzz_support.hpp"
#include "rle/environment.hpp"
#include "rle/error.hpp"
#include "setup/config.hpp"
#include "setup/registry.hpp"

namespace fs = std::filesystem;
using namespace rle;
using namespace rle::engine;

namespace {

constexpr const char* kTarget = "fuzz_config";

struct Fixture {
  fs::path dir;            // WORKDIR/configs: a copy of the source tree's configs/
  fs::path config, other;  // dir/fuzz.toml, dir/other.toml
  fs::path resolved;       // WORKDIR/resolved.toml
};

Fixture* fixture = nullptr;

[[noreturn]] void finding(const std::string& what) { fuzz::finding(kTarget, what); }

// Everything of a resolved config but its first line (which names the file it came from).
std::string body(const std::string& toml) {
  const auto nl = toml.find('\n');
  return nl == std::string::npos ? "" : toml.substr(nl + 1);
}

// The environment's factory gets the bound values: it must build, reset and step (or throw an
// rle::Error-derived exception for a value it cannot use).
void build_env(const Plan& plan) {
  std::unique_ptr<Environment> env;
  try {
    env = factory<EnvironmentFactory>(*plan.env.component).make(plan.env.config);
  } catch (const std::exception&) {
    return;  // a factory may refuse a value; the engine reports it as a config error
  }
  if (!env) finding("environment factory '" + plan.env.component->name + "' returned null");
  const auto size = static_cast<std::size_t>(env->spec().observation.size());
  auto obs = env->reset(plan.seed());
  if (obs.size() != size) finding("reset() returned a wrong-sized observation");
  const auto step = env->step(0);
  if (step.observation.size() != size) finding("step() returned a wrong-sized observation");
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  fixture = new Fixture;
  const fs::path& root = fuzz::workdir("config");
  fixture->dir = root / "configs";
  fs::copy(RLE_FUZZ_CONFIG_DIR, fixture->dir, fs::copy_options::recursive);
  fixture->config = fixture->dir / "fuzz.toml";
  fixture->other = fixture->dir / "other.toml";
  fixture->resolved = root / "resolved.toml";
  if (fuzz::built_plugins().components().empty()) finding("no plugins in " RLE_FUZZ_PLUGIN_DIR);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  // The harness reads only its own files: a path into /proc, /sys or /dev could name a huge or
  // blocking "regular" file (e.g. /proc/kcore), which says nothing about the engine.
  for (std::string_view special : {"/proc", "/sys", "/dev"})
    if (input.find(special) != std::string_view::npos) return -1;

  std::string main_text, other_text;
  std::vector<std::string> sets;
  bool has_other = false;
  std::size_t pos = 0;
  while (pos < input.size()) {
    std::size_t end = input.find('\n', pos);
    const std::size_t next = end == std::string_view::npos ? input.size() : end + 1;
    const std::string_view line = input.substr(pos, (end == std::string_view::npos ? input.size() : end) - pos);
    if (line == "#@other" || line == "#@other\r") {
      other_text = std::string(input.substr(next));
      has_other = true;
      break;
    }
    if (line.substr(0, 6) == "#@set ") sets.emplace_back(line.substr(6));
    else main_text.append(input.substr(pos, next - pos));
    pos = next;
  }
  fuzz::write_file(fixture->config, main_text);
  std::error_code ec;
  if (has_other) fuzz::write_file(fixture->other, other_text);
  else fs::remove(fixture->other, ec);

  RawConfig raw;
  try {
    raw = load_config(fixture->config);
  } catch (const std::exception&) {
    return 0;
  }
  for (const auto& s : sets) {
    try {
      apply_override(raw, s);
    } catch (const std::exception&) {
      return 0;  // the engine stops at the first bad --set
    }
  }

  std::string first;
  try {
    Plan plan = resolve(raw, fuzz::built_plugins());
    (void)plan.name();
    (void)plan.seed();
    // The [plugins] paths are not loaded here (the registry is the built plugins only), and the
    // engine refuses a path that does not exist before any config.toml is written: leave them out.
    plan.plugin_paths.clear();
    first = plan.to_toml(plan.env_engine.get_int("max_episode_steps"));
    build_env(plan);
  } catch (const std::exception&) {
    return 0;
  }

  // The resolved config, loaded and resolved again, is the same config.
  fuzz::write_file(fixture->resolved, first);
  std::string second;
  try {
    Plan again = resolve(load_config(fixture->resolved), fuzz::built_plugins());
    second = again.to_toml(again.env_engine.get_int("max_episode_steps"));
  } catch (const std::exception& e) {
    finding(std::string("the resolved config does not load: ") + e.what() + "\n--- resolved config:\n" + first);
  }
  if (body(first) != body(second))
    finding("the resolved config resolves to another config\n--- first:\n" + first + "--- second:\n" + second);
  return 0;
}
