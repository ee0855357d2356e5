// An environment plugin as every caller of it uses it (runs, evaluations, `engine check`, the
// Python module, the tools): each call through the plugin boundary, so that whatever it throws
// ends in one line naming the plugin and the call, and each value it returns held to the
// environment's contract (observations of the spec's size, finite; rewards finite).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "rle/environment.hpp"

namespace rle::engine {

class CheckedEnvironment {
 public:
  // The spec is read once, here (make_environment has checked it). `context` follows each call's
  // name in messages ("step() in evaluation").
  CheckedEnvironment(std::unique_ptr<Environment> env, std::string name, std::string_view context = "");
  // `env` outlives this.
  CheckedEnvironment(Environment& env, std::string name, std::string_view context = "");

  const EnvSpec& spec() const { return spec_; }
  Environment& plugin() const { return *env_; }
  const std::string& name() const { return name_; }

  // `at_step`: the run's step being taken, for messages (0: none).
  std::span<const float> reset(std::optional<std::uint64_t> seed, std::int64_t at_step = 0);
  Step step(std::int64_t action, std::int64_t at_step = 0);

 private:
  std::unique_ptr<Environment> owned_;
  Environment* env_;
  std::string name_, reset_call_, step_call_;
  EnvSpec spec_;
};

}  // namespace rle::engine
