// engine check of an explorer: actions in range over the whole schedule, the schedule's values,
// and actions as a function of the step, the Q-values and the generator state.
#include <algorithm>

#include <fmt/format.h>

#include "check/check.hpp"
#include "contracts/components.hpp"
#include "contracts/validate.hpp"
#include "rle/explorer.hpp"
#include "setup/boundary.hpp"

namespace rle::engine {
namespace {

class Probe {
 public:
  explicit Probe(const Plan& plan) : name_(plan.explorer.component->name) {
    n_actions_ = make_environment(plan)->spec().action.n;
    total_ = plan.experiment_config().total_timesteps;
    explorer_ = make_explorer(plan, {total_, n_actions_});
    q_.resize(static_cast<std::size_t>(n_actions_));
  }

  std::int64_t total() const { return total_; }
  std::int64_t n_actions() const { return n_actions_; }
  std::string_view value_name() const { return explorer_->value_name(); }

  // The action at `step` for Q-values drawn from `q_rng`.
  std::int64_t act(std::int64_t step, Generator& rng, Generator& q_rng) {
    for (auto& q : q_) q = static_cast<float>(q_rng.uniform(-1, 1));
    const QValues q_values = [&] { return std::span<const float>(q_); };
    const PluginCall call{Kind::explorer, name_, "act()"};
    const auto action = plugin_call(call, [&] { return explorer_->act(q_values, step, rng); });
    require(action_violation(action, n_actions_), call);
    return action;
  }
  double value(std::int64_t step) const {
    const PluginCall call{Kind::explorer, name_, "value()"};
    const double v = plugin_call(call, [&] { return explorer_->value(step); });
    require(schedule_violation(v), call);
    return v;
  }

 private:
  std::string name_;
  std::int64_t n_actions_ = 0, total_ = 0;
  std::unique_ptr<Explorer> explorer_;
  std::vector<float> q_;
};

// Steps spread over the run, first and last included.
std::vector<std::int64_t> steps_of(std::int64_t total, int count) {
  std::vector<std::int64_t> steps;
  for (int i = 0; i < count; ++i) steps.push_back((total - 1) * i / (count - 1));
  return steps;
}

Outcome actions_in_range(const Plan& plan) {
  Probe probe(plan);
  Generator rng(kCheckSeed), q(kCheckSeed + 1);
  std::vector<std::int64_t> chosen(static_cast<std::size_t>(probe.n_actions()));
  for (const auto step : steps_of(probe.total(), 2000)) ++chosen[static_cast<std::size_t>(probe.act(step, rng, q))];
  const auto used = std::count_if(chosen.begin(), chosen.end(), [](std::int64_t n) { return n > 0; });
  return {Verdict::pass, fmt::format("2000 steps over {} timesteps: every action in [0, {}), {} of them chosen",
                                     probe.total(), probe.n_actions(), used)};
}

Outcome schedule(const Plan& plan) {
  const Probe probe(plan);
  const auto t = probe.total();
  return {Verdict::pass, fmt::format("{} {:.4g} at step 0, {:.4g} at {}, {:.4g} at {}", probe.value_name(),
                                     probe.value(0), probe.value(t / 2), t / 2, probe.value(t - 1), t - 1)};
}

Outcome same_generator(const Plan& plan) {
  Probe probe(plan);
  for (const auto step : steps_of(probe.total(), 50)) {
    Generator a(kCheckSeed + static_cast<std::uint64_t>(step)), b = a, qa(kCheckSeed), qb(kCheckSeed);
    const bool same_action = probe.act(step, a, qa) == probe.act(step, b, qb);
    if (!same_action || a.state().state != b.state().state || a.state().increment != b.state().increment)
      return {Verdict::fail, fmt::format("at step {} the same generator state and Q-values give different actions or "
                                         "leave the generator in different states",
                                         step)};
  }
  return {Verdict::pass, "50 steps: the same generator state and Q-values give the same action and draws"};
}

}  // namespace

void check_explorer(const Plan& plan, Checklist& checks) {
  checks.check(
      "builds",
      [&] {
        const Probe probe(plan);
        return Outcome{Verdict::pass, fmt::format("for {} actions over {} timesteps, logging '{}'", probe.n_actions(),
                                                  probe.total(), probe.value_name())};
      },
      /*required=*/true);
  checks.check("actions in range", [&] { return actions_in_range(plan); });
  checks.check("schedule", [&] { return schedule(plan); });
  checks.check("same generator, same action", [&] { return same_generator(plan); });
}

}  // namespace rle::engine
