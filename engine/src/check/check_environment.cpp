// engine check of an environment: its spec, its observations, determinism (Gymnasium's
// check_env and its reset(seed) then reset() rule, PR #1086), invalid actions, state round trips.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>
#include <vector>

#include <fmt/format.h>

#include "check/check.hpp"
#include "contracts/checked_environment.hpp"
#include "contracts/components.hpp"
#include "rle/environment.hpp"
#include "rle/random.hpp"
#include "setup/boundary.hpp"

namespace rle::engine {
namespace {

constexpr std::int64_t kEpisodeCap = 1000;  // steps per episode when the spec sets no time limit

struct Played {
  std::vector<std::vector<float>> observations;  // the reset's, then each step's
  std::vector<double> rewards;
  std::vector<bool> terminated;
  bool operator==(const Played&) const = default;
};

// One environment, every call at the boundary and every value validated.
class Probe {
 public:
  explicit Probe(const Plan& plan) : env_(make_environment(plan), plan.env.component->name) {}

  const EnvSpec& spec() const { return env_.spec(); }
  Environment& raw() { return env_.plugin(); }
  std::int64_t episode_cap() const { return spec().max_episode_steps > 0 ? spec().max_episode_steps : kEpisodeCap; }

  std::vector<float> reset(std::optional<std::uint64_t> seed) {
    const auto obs = env_.reset(seed);
    return {obs.begin(), obs.end()};
  }
  Step step(std::int64_t action, std::vector<float>& observation) {
    const Step s = env_.step(action);
    observation.assign(s.observation.begin(), s.observation.end());
    return s;
  }

  // An episode from reset(seed) (or reset() without one) with actions drawn from `actions`, to
  // its end or the time limit.
  Played episode(std::optional<std::uint64_t> seed, Generator& actions) {
    Played p;
    p.observations.push_back(reset(seed));
    for (std::int64_t t = 0; t < episode_cap(); ++t) {
      std::vector<float> obs;
      const Step s = step(static_cast<std::int64_t>(actions.below(spec().action.n)), obs);
      p.observations.push_back(std::move(obs));
      p.rewards.push_back(s.reward);
      p.terminated.push_back(s.terminated);
      if (s.terminated) break;
    }
    return p;
  }

 private:
  CheckedEnvironment env_;
};

Outcome spec(const Plan& plan) {
  const Probe probe(plan);  // make_environment refuses a spec that spec_violation finds wrong
  const EnvSpec& s = probe.spec();
  int infinite = 0;
  for (std::size_t i = 0; i < s.observation.low.size(); ++i)
    infinite += std::isinf(s.observation.low[i]) + std::isinf(s.observation.high[i]);
  return {Verdict::pass, fmt::format("{}: {} observation values ({} infinite bounds), {} actions, time limit {}", s.id,
                                     s.observation.size(), infinite, s.action.n, s.max_episode_steps)};
}

// Observations finite, of the spec's size and inside its bounds, over episodes of random actions.
Outcome observations(const Plan& plan, double& steps_per_second) {
  Probe probe(plan);
  Generator actions(kCheckSeed);
  const Box& box = probe.spec().observation;
  std::int64_t steps = 0, outside = 0;
  std::string first;
  const auto start = std::chrono::steady_clock::now();
  for (int e = 0; e < 10 && steps < 20'000; ++e) {
    const Played p = probe.episode(e == 0 ? std::optional(kCheckSeed) : std::nullopt, actions);
    steps += static_cast<std::int64_t>(p.rewards.size());
    for (std::size_t t = 0; t < p.observations.size(); ++t)
      for (std::size_t i = 0; i < box.low.size(); ++i) {
        const float x = p.observations[t][i];
        if (x >= box.low[i] && x <= box.high[i]) continue;
        if (outside++ == 0)
          first = fmt::format("observation[{}] = {} outside [{}, {}] in episode {} step {}", i, x, box.low[i],
                              box.high[i], e, t);
      }
  }
  steps_per_second = steps / std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (outside > 0) {
    // A warning where the spec says its observations may leave the box (as Gymnasium's LunarLander's do).
    const bool declared = probe.spec().observations_may_leave_box;
    return {declared ? Verdict::warn : Verdict::fail,
            fmt::format("{} values outside the declared bounds, first {}{}", outside, first,
                        declared ? " (its spec says they may leave them)" : "")};
  }
  return {Verdict::pass, fmt::format("{} steps, every value finite and within the bounds", steps)};
}

Outcome same_episode(const Plan& plan) {
  Probe a(plan), b(plan);
  Generator actions_a(kCheckSeed), actions_b(kCheckSeed);
  for (int e = 0; e < 3; ++e) {
    const std::optional<std::uint64_t> seed = e == 0 ? std::optional(kCheckSeed) : std::nullopt;
    const Played pa = a.episode(seed, actions_a), pb = b.episode(seed, actions_b);
    if (pa != pb)
      return {Verdict::fail, fmt::format("two environments given reset(seed={}) and the same actions differ in "
                                         "episode {}: not deterministic given its seed and actions",
                                         kCheckSeed, e)};
  }
  return {Verdict::pass, "3 episodes identical bit for bit in two environments"};
}

Outcome reset_after_seed(const Plan& plan) {
  Probe a(plan), b(plan);
  a.reset(kCheckSeed);
  const auto first = a.reset(std::nullopt);
  a.reset(kCheckSeed);
  const auto again = a.reset(std::nullopt);
  b.reset(kCheckSeed);
  const auto other = b.reset(std::nullopt);
  if (first != again || first != other)
    return {Verdict::fail,
            "reset() after reset(seed) does not give the same observation each time: the seed must "
            "fix the stream that reset() continues"};
  return {Verdict::pass, "reset(seed) then reset() gives the same observation, again and in another environment"};
}

Outcome seeds_differ(const Plan& plan) {
  Probe probe(plan);
  std::vector<std::vector<float>> firsts;
  for (std::uint64_t seed = 1; seed <= 8; ++seed) {
    auto obs = probe.reset(seed);
    if (std::find(firsts.begin(), firsts.end(), obs) == firsts.end()) firsts.push_back(std::move(obs));
  }
  if (firsts.size() == 1) return {Verdict::warn, "seeds 1 to 8 all give the same first observation"};
  return {Verdict::pass, fmt::format("seeds 1 to 8 give {} different first observations", firsts.size())};
}

// What step(action) of a fresh reset does: refused with an rle::EnvironmentError, or not.
std::optional<std::string> refusal_of(const Plan& plan, std::int64_t action, bool after_termination) {
  Probe probe(plan);
  if (after_termination) {
    Generator actions(kCheckSeed);
    bool ended = false;
    for (int e = 0; e < 10 && !ended; ++e) {
      const Played p = probe.episode(e == 0 ? std::optional(kCheckSeed) : std::nullopt, actions);
      ended = !p.terminated.empty() && p.terminated.back();
    }
    if (!ended) return "no episode of random actions terminated";
  } else {
    probe.reset(kCheckSeed);
  }
  try {
    probe.raw().step(action);
  } catch (const EnvironmentError&) {
    return std::nullopt;
  } catch (const std::exception& e) {
    return fmt::format("threw '{}', not an rle::EnvironmentError", e.what());
  } catch (...) {
    return "threw something that is not an rle::EnvironmentError";
  }
  return "accepted it";
}

Outcome invalid_actions(const Plan& plan) {
  const std::int64_t n = Probe(plan).spec().action.n;
  for (const std::int64_t action : {std::int64_t{-1}, n}) {
    if (auto wrong = refusal_of(plan, action, false))
      return {Verdict::fail, fmt::format("step({}) with {} actions {}", action, n, *wrong)};
  }
  return {Verdict::pass, fmt::format("step(-1) and step({}) raise rle::EnvironmentError", n)};
}

Outcome after_termination(const Plan& plan) {
  const auto wrong = refusal_of(plan, 0, true);
  if (!wrong) return {Verdict::pass, "step() after terminated raises rle::EnvironmentError"};
  if (*wrong == "no episode of random actions terminated") return {Verdict::skip, *wrong};
  if (*wrong == "accepted it")
    return {Verdict::warn,
            "step() after terminated goes on without an error (Gymnasium warns; the engine never "
            "does it)"};
  return {Verdict::fail, "step() after terminated " + *wrong};
}

Outcome state_round_trip(const Plan& plan) {
  Probe a(plan), b(plan);
  Generator actions(kCheckSeed);
  a.reset(kCheckSeed);
  std::vector<float> obs_a, obs_b;
  for (int t = 0; t < 10; ++t)
    if (a.step(static_cast<std::int64_t>(actions.below(a.spec().action.n)), obs_a).terminated)
      obs_a = a.reset(std::nullopt);
  const std::string name = plan.env.component->name;
  const auto state = plugin_call({Kind::environment, name, "state()"}, [&] { return a.raw().state(); });
  if (state.empty()) return {Verdict::skip, "state() is not offered"};
  b.reset(kCheckSeed + 1);
  const PluginCall set{Kind::environment, name, "set_state()"};
  std::span<const float> restored;
  try {
    restored = b.raw().set_state(state);
  } catch (const EnvironmentError& e) {  // the SDK's default: state() alone is offered
    return {Verdict::skip,
            fmt::format("state() gives {} values, set_state() is not offered ({})", state.size(), e.what())};
  } catch (...) {
    rethrow_from_plugin(set);
  }
  if (!std::equal(restored.begin(), restored.end(), obs_a.begin(), obs_a.end()))
    return {Verdict::fail, "set_state(state()) returns another observation than the state's"};
  for (int t = 0; t < 50; ++t) {
    const auto action = static_cast<std::int64_t>(actions.below(a.spec().action.n));
    const Step sa = a.step(action, obs_a), sb = b.step(action, obs_b);
    if (obs_a != obs_b || sa.reward != sb.reward || sa.terminated != sb.terminated)
      return {Verdict::fail, fmt::format("after set_state(state()) the two environments differ at step {}", t + 1)};
    if (sa.terminated) break;
  }
  return {Verdict::pass, fmt::format("{} state values; set_state() continues exactly where state() was", state.size())};
}

}  // namespace

void check_environment(const Plan& plan, Checklist& checks) {
  double steps_per_second = 0;
  checks.check(
      "spec", [&] { return spec(plan); }, /*required=*/true);
  checks.check("observations", [&] { return observations(plan, steps_per_second); });
  checks.check("same seed and actions, same episode", [&] { return same_episode(plan); });
  checks.check("reset() after reset(seed)", [&] { return reset_after_seed(plan); });
  checks.check("different seeds", [&] { return seeds_differ(plan); });
  checks.check("invalid actions", [&] { return invalid_actions(plan); });
  checks.check("step after terminated", [&] { return after_termination(plan); });
  checks.check("state() / set_state()", [&] { return state_round_trip(plan); });
  checks.check("speed", [&] {
    if (steps_per_second == 0) return Outcome{Verdict::skip, "no steps measured"};
    return Outcome{Verdict::info, fmt::format("{:.0f} steps per second (one core)", steps_per_second)};
  });
}

}  // namespace rle::engine
