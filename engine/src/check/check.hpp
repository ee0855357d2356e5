// engine check: a conformance run for one plugin component, property by property, with the
// validators the engine applies to every run (contracts/validate.hpp) and the boundary's errors.
// Each property prints one line (PASS, WARN, SKIP, INFO or FAIL and why); a plugin passes when no
// property fails. Gymnasium's check_env and SB3's env_checker do this for Python environments.
#pragma once

#include <cstdint>
#include <functional>
#include <iosfwd>
#include <string>
#include <string_view>

#include "setup/config.hpp"

namespace rle::engine {

// Every check draws its actions, observations and generators from streams of this seed, so a
// check gives the same lines every time.
inline constexpr std::uint64_t kCheckSeed = 12345;

enum class Verdict { pass, warn, skip, info, fail };

struct Outcome {
  Verdict verdict = Verdict::pass;
  std::string detail;
};

// Runs properties and prints their lines. A property that throws fails with the error's message,
// except a ConfigError, which goes on (bad input: the caller locates it in the config).
class Checklist {
 public:
  explicit Checklist(std::ostream& out) : out_(out) {}
  // Runs `property` unless a property before it marked as `required` failed (then it is skipped).
  void check(std::string_view name, const std::function<Outcome()>& property, bool required = false);
  int failed() const { return counts_[static_cast<int>(Verdict::fail)]; }
  // "N passed, N warned, N skipped, N failed".
  std::string summary() const;

 private:
  std::ostream& out_;
  int counts_[5] = {};
  bool blocked_ = false;
};

// The properties of the plan's component of each kind (the lists; docs/plugins.md says
// what each one means). The other roles of the plan give the context: the environment's spec for
// a network, replay buffer or explorer, experiment.total_timesteps for schedules.
void check_environment(const Plan& plan, Checklist& checks);
void check_network(const Plan& plan, Checklist& checks);
void check_replay(const Plan& plan, Checklist& checks);
void check_explorer(const Plan& plan, Checklist& checks);

}  // namespace rle::engine
