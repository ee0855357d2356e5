#include "setup/boundary.hpp"

#include <exception>

#include <fmt/format.h>

#include "errors.hpp"
#include "setup/registry.hpp"

namespace rle::engine {
namespace {

// LibTorch's c10::Error appends its backtrace to the message.
std::string first_line(std::string_view message) { return std::string(message.substr(0, message.find('\n'))); }

}  // namespace

std::string describe(const PluginCall& call) {
  const std::string who = fmt::format("{} plugin '{}'", kind_name(call.kind), call.plugin);
  const std::string named = call.what.empty() ? who : fmt::format("{} {}", who, call.what);
  return call.step > 0 ? fmt::format("step {}: {}", call.step, named) : named;
}

void rethrow_from_plugin(const PluginCall& call) {
  std::string message;
  try {
    throw;
  } catch (const BadInput&) {
    throw;
  } catch (const RunFailure&) {
    throw;
  } catch (const Interrupted&) {
    throw;
  } catch (const std::exception& e) {
    if (call.stage == Stage::build && dynamic_cast<const ConfigError*>(&e)) throw;
    message = first_line(e.what());
  } catch (...) {
    message = "it threw something that is not a std::exception";
  }
  const std::string prefix = call.what.empty()
                                 ? fmt::format("{} plugin '{}' failed to build", kind_name(call.kind), call.plugin)
                                 : describe(call) + " failed";
  if (call.stage == Stage::build) throw BadInput(prefix + ": " + message);
  throw RunFailure(prefix + ": " + message);
}

}  // namespace rle::engine
