#include "setup/registry.hpp"

#include <boost/dll/shared_library.hpp>
#include <boost/system/system_error.hpp>

#include <dlfcn.h>
#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <set>

#include "io/files.hpp"
#include "rle/config.hpp"
#include "rle/error.hpp"
#include "rle/plugin.hpp"
#include "setup/boundary.hpp"

namespace fs = std::filesystem;

namespace rle::engine {
namespace {

std::vector<fs::path> split_path_list(const char* list) {
  std::vector<fs::path> out;
  if (!list) return out;
  std::string_view rest(list);
  while (!rest.empty()) {
    auto colon = rest.find(':');
    auto item = rest.substr(0, colon);
    if (!item.empty()) out.emplace_back(item);
    rest = colon == std::string_view::npos ? std::string_view() : rest.substr(colon + 1);
  }
  return out;
}

bool is_plugin_candidate(const fs::directory_entry& entry) {
  return entry.is_regular_file() && entry.path().extension() == ".so";
}

}  // namespace

std::string_view kind_name(Kind kind) {
  switch (kind) {
    case Kind::environment: return "environment";
    case Kind::network: return "network";
    case Kind::replay: return "replay";
    case Kind::explorer: return "explorer";
  }
  return "unknown";
}

Keys keys_of(const Component& component) {
  return plugin_call({component.kind, component.name, "keys()", Stage::build},
                     [&] { return component.factory->keys(); });
}

std::vector<fs::path> plugin_search_path(const std::vector<fs::path>& cli_paths,
                                         const std::vector<fs::path>& config_paths) {
  std::vector<fs::path> path = cli_paths;
  for (auto& p : split_path_list(std::getenv("RLE_PLUGIN_PATH"))) path.push_back(p);
  path.insert(path.end(), config_paths.begin(), config_paths.end());
  if (fs::path installed = (engine_directory() / ".." / "lib" / "rle" / "plugins").lexically_normal();
      fs::is_directory(installed))
    path.push_back(installed);
  return path;
}

Registry::Registry(const std::vector<fs::path>& search_path) {
  std::set<fs::path> seen;
  for (const auto& entry : search_path) {
    std::error_code ec;
    if (!fs::exists(entry, ec)) throw PluginError("plugin path '" + entry.string() + "' does not exist");
    std::vector<fs::path> files;
    if (fs::is_directory(entry)) {
      for (const auto& item : fs::directory_iterator(entry))
        if (is_plugin_candidate(item)) files.push_back(item.path());
      std::sort(files.begin(), files.end());
    } else {
      files.push_back(entry);
    }
    for (const auto& file : files)
      if (seen.insert(fs::weakly_canonical(file)).second) load(file);
  }
}

void Registry::load(const fs::path& file) {
  auto reject = [&](std::string reason) { rejected_.push_back({file, std::move(reason)}); };
  boost::dll::shared_library* library = nullptr;
  try {
    // Never freed: the engine never unloads a plugin.
    library = new boost::dll::shared_library(file.string(),
                                             boost::dll::load_mode::rtld_now | boost::dll::load_mode::rtld_local);
  } catch (const boost::system::system_error&) {
    // Boost.DLL swallows dlerror(); a second, direct attempt recovers the loader's reason.
    void* handle = dlopen(file.c_str(), RTLD_NOW | RTLD_LOCAL);
    const char* why = handle ? nullptr : dlerror();
    return reject(std::string("cannot be loaded: ") + (why ? why : "unknown reason"));
  }
  if (!library->has(RLE_ENTRY_POINT)) return reject("not an rle plugin (no " RLE_ENTRY_POINT " entry point)");
  const rle_manifest* manifest = library->get<const rle_manifest*()>(RLE_ENTRY_POINT)();
  if (!manifest) return reject(RLE_ENTRY_POINT "() returned no manifest");
  if (manifest->abi_version != RLE_ABI_VERSION)
    return reject("plugin ABI version " + std::to_string(manifest->abi_version) + ", engine expects " +
                  std::to_string(RLE_ABI_VERSION));
  if (!manifest->fingerprint || std::strcmp(manifest->fingerprint, RLE_BUILD_FINGERPRINT) != 0)
    return reject(std::string("build fingerprint '") + (manifest->fingerprint ? manifest->fingerprint : "") +
                  "', engine expects '" RLE_BUILD_FINGERPRINT "'");
  const std::string plugin = manifest->plugin_name ? manifest->plugin_name : "?";
  for (std::uint32_t i = 0; i < manifest->component_count; ++i) {
    const rle_component& c = manifest->components[i];
    if (c.kind < static_cast<std::uint32_t>(Kind::environment) || c.kind > static_cast<std::uint32_t>(Kind::explorer) ||
        !c.name || !c.factory)
      return reject("component " + std::to_string(i) + " of plugin '" + plugin + "' is malformed");
  }
  for (std::uint32_t i = 0; i < manifest->component_count; ++i) {
    const rle_component& c = manifest->components[i];
    components_.push_back({static_cast<Kind>(c.kind), c.name, c.version ? c.version : "",
                           c.description ? c.description : "", plugin,
                           manifest->plugin_version ? manifest->plugin_version : "", file,
                           static_cast<const ComponentFactory*>(c.factory)});
  }
}

void Registry::require_no_rejected() const {
  if (rejected_.empty()) return;
  const Rejected& r = rejected_.front();
  throw PluginError("plugin file '" + r.file.string() + "' rejected: " + r.reason);
}

std::vector<const Component*> Registry::find_any_kind(std::string_view name) const {
  std::vector<const Component*> out;
  for (const auto& c : components_)
    if (c.name == name) out.push_back(&c);
  return out;
}

const Component& Registry::find(Kind kind, std::string_view name) const {
  std::vector<const Component*> matches;
  std::vector<std::string> names;
  for (const auto& c : components_) {
    if (c.kind != kind) continue;
    if (c.name == name) matches.push_back(&c);
    if (std::find(names.begin(), names.end(), c.name) == names.end()) names.push_back(c.name);
  }
  const std::string what = std::string(kind_name(kind)) + " plugin '" + std::string(name) + "'";
  if (matches.size() > 1)
    throw PluginError(what + " is provided by two files: " + matches[0]->file.string() + " and " +
                      matches[1]->file.string());
  if (matches.empty()) {
    std::string available;
    for (const auto& n : names) available += (available.empty() ? "" : ", ") + n;
    std::string other;
    for (const auto* c : find_any_kind(name))
      other = "; '" + c->name + "' is " + (c->kind == Kind::environment ? "an " : "a ") +
              std::string(kind_name(c->kind)) + " plugin";
    throw PluginError("unknown " + what + did_you_mean(name, names) + other +
                      "; available: " + (available.empty() ? "none" : available));
  }
  return *matches.front();
}

}  // namespace rle::engine
