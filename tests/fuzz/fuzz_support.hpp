// What the fuzz targets share: a private work directory in /dev/shm, writing an input there, the
// built plugins, a Plan from a config text, and the two ways an input can end.
#pragma once

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <string_view>
#include <typeinfo>
#include <vector>

#include "rle/error.hpp"
#include "setup/config.hpp"
#include "setup/registry.hpp"

namespace rle::fuzz {

// A broken invariant: reported with abort(), which libFuzzer records as a crash with its input.
[[noreturn]] inline void finding(const std::string& target, const std::string& what) {
  std::fprintf(stderr, "%s: FINDING: %s\n", target.c_str(), what.c_str());
  std::fflush(stderr);
  std::abort();
}

inline void write_file(const std::filesystem::path& path, std::string_view bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out) finding("fuzz", "cannot write " + path.string());
}

// The target's own directory, /dev/shm/rle-fuzz-NAME-PID: created empty on first use, removed at exit.
inline const std::filesystem::path& workdir(const std::string& name) {
  static const std::filesystem::path dir = [&] {
    auto d = std::filesystem::path("/dev/shm") / ("rle-fuzz-" + name + "-" + std::to_string(getpid()));
    std::filesystem::remove_all(d);
    std::filesystem::create_directories(d);
    return d;
  }();
  static const bool removed_at_exit = std::atexit([] {
                                        std::error_code ec;
                                        std::filesystem::remove_all(dir, ec);
                                      }) == 0;
  (void)removed_at_exit;
  return dir;
}

// The plugins the build made (the registry never unloads them).
inline const engine::Registry& built_plugins() {
  static const auto* registry = [] {
    auto* r = new engine::Registry(std::vector<std::filesystem::path>{RLE_FUZZ_PLUGIN_DIR});
    r->require_no_rejected();
    return r;
  }();
  return *registry;
}

// A config resolved as `engine run` resolves it; it may extend the shipped ones by their path
// (RLE_FUZZ_CONFIG_DIR).
inline engine::Plan plan_of(const std::string& name, const std::string& toml) {
  const auto path = workdir(name) / (name + ".toml");
  write_file(path, toml);
  return engine::resolve(engine::load_config(path), built_plugins());
}

// An input ends well when it is read, or refused as bad input: an rle::Error, which the engine
// reports in one line with exit 2. Anything else it throws is a finding.
template <class Read>
void expect_read_or_refused(const std::string& target, Read read) {
  try {
    read();
  } catch (const Error&) {
  } catch (const std::exception& e) {
    finding(target, std::string("not refused as bad input (exit 2) but with ") + typeid(e).name() + ": " + e.what());
  }
}

}  // namespace rle::fuzz
