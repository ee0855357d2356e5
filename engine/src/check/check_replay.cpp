// engine check of a replay buffer: its batches as the trainer validates them, sampling as a
// function of the generator, the capacity, priorities, and checkpoints that restore it exactly.
#include <set>

#include <fmt/format.h>

#include "check/check.hpp"
#include "contracts/components.hpp"
#include "contracts/validate.hpp"
#include "rle/bytes.hpp"
#include "rle/replay.hpp"
#include "setup/boundary.hpp"
#include "setup/registry.hpp"

namespace rle::engine {
namespace {

constexpr std::int64_t kFed = 300;  // transitions added before sampling
constexpr std::int64_t kBatch = 32;

bool same(const Batch& a, const Batch& b) {
  return a.size == b.size && a.observation_size == b.observation_size && a.observations == b.observations &&
         a.next_observations == b.next_observations && a.actions == b.actions && a.rewards == b.rewards &&
         a.discounts == b.discounts && a.weights == b.weights && a.indices == b.indices;
}

// A buffer of the plan, each call at the boundary, fed transitions numbered from 0: transition i
// has observation[0] = i, and episodes that terminate or are truncated now and then.
class Probe {
 public:
  Probe(const Plan& plan, const ReplayContext& context, std::int64_t n_actions)
      : replay_(make_replay(plan, context)),
        name_(plan.replay.component->name),
        obs_size_(context.observation_size),
        n_actions_(n_actions) {}

  ReplayBuffer& raw() { return *replay_; }
  PluginCall call(std::string_view what) const { return {Kind::replay, name_, what}; }

  void feed(std::int64_t count) {
    for (std::int64_t k = 0; k < count; ++k, ++fed_) {
      std::vector<float> obs(static_cast<std::size_t>(obs_size_), 0.5f), next = obs;
      obs[0] = static_cast<float>(fed_), next[0] = static_cast<float>(fed_) + 0.5f;
      const Transition t{obs,  fed_ % n_actions_, 0.01 * static_cast<double>(fed_ % 7),
                         next, fed_ % 50 == 49,   fed_ % 37 == 36};
      plugin_call(call("add()"), [&] { replay_->add(t); });
    }
  }
  std::int64_t fed() const { return fed_; }
  void numbered_as(const Probe& other) { fed_ = other.fed_; }  // a loaded buffer goes on from the saved one
  std::int64_t size() {
    return plugin_call(call("size()"), [&] { return replay_->size(); });
  }

  Batch sample(std::int64_t batch_size, Generator& rng) {
    Batch batch;
    const PluginCall sample = call("sample()");
    plugin_call(sample, [&] { replay_->sample(batch_size, rng, batch); });
    require(batch_violation(batch, {batch_size, obs_size_, n_actions_, replay_->uses_priorities()}), sample);
    return batch;
  }

  // New priorities for a batch's samples, from |TD errors| drawn with `rng`.
  void reprioritise(const Batch& batch, Generator& rng) {
    std::vector<float> td(batch.indices.size());
    for (auto& x : td) x = static_cast<float>(rng.uniform(0, 2));
    plugin_call(call("update_priorities()"), [&] { replay_->update_priorities(batch.indices, td); });
  }

 private:
  std::unique_ptr<ReplayBuffer> replay_;
  std::string name_;
  std::int64_t obs_size_, n_actions_, fed_ = 0;
};

struct Context {
  ReplayContext replay;
  std::int64_t n_actions;
};

Context context_of(const Plan& plan) {
  const EnvSpec spec = make_environment(plan)->spec();
  return {{spec.observation.size(), plan.agent_config().gamma, plan.experiment_config().total_timesteps},
          spec.action.n};
}

Outcome batches(const Plan& plan, const Context& c) {
  Probe probe(plan, c.replay, c.n_actions);
  probe.feed(kFed);
  const std::int64_t size = probe.size();
  if (size < 1 || size > kFed) return {Verdict::fail, fmt::format("size() is {} after {} add() calls", size, kFed)};
  Generator rng(kCheckSeed);
  for (const std::int64_t b : {std::int64_t{1}, kBatch, std::int64_t{128}}) probe.sample(b, rng);
  return {Verdict::pass, fmt::format("batches of 1, {} and 128 from {} transitions: sizes, fields, discounts in "
                                     "[0, 1], weights finite and >= 0",
                                     kBatch, size)};
}

Outcome same_generator(const Plan& plan, const Context& c) {
  Probe probe(plan, c.replay, c.n_actions);
  probe.feed(kFed);
  Generator a(kCheckSeed), b(kCheckSeed);
  for (int i = 0; i < 5; ++i)
    if (!same(probe.sample(kBatch, a), probe.sample(kBatch, b)))
      return {Verdict::fail, "two samples from the same generator state differ"};
  return {Verdict::pass, "5 batches, each drawn twice from the same generator state, identical"};
}

// The plan with the buffer's buffer_size set to `capacity`, if it has that key.
std::optional<Plan> with_capacity(const Plan& plan, std::int64_t capacity) {
  std::map<std::string, Value> given(plan.replay.config.values().begin(), plan.replay.config.values().end());
  if (!given.contains("buffer_size")) return std::nullopt;
  given["buffer_size"] = capacity;
  Plan small = plan;
  small.replay.config = ConfigView(plan.replay.config.table(), keys_of(*plan.replay.component), given);
  return small;
}

Outcome capacity(const Plan& plan, const Context& c) {
  constexpr std::int64_t kCapacity = 64;
  const auto small = with_capacity(plan, kCapacity);
  if (!small) return {Verdict::skip, "no buffer_size key"};
  Probe probe(*small, c.replay, c.n_actions);
  probe.feed(3 * kCapacity + 5);
  if (const auto size = probe.size(); size != kCapacity)
    return {Verdict::fail,
            fmt::format("size() is {} after {} add() calls with buffer_size {}", size, probe.fed(), kCapacity)};
  // Multi-step buffers store a transition some steps after its first observation, so the test
  // asks only that nothing from before the last wrap-around is sampled, and no more than
  // buffer_size different transitions.
  Generator rng(kCheckSeed);
  const float dropped = static_cast<float>(probe.fed() - 2 * kCapacity);
  std::set<float> sampled;
  for (int i = 0; i < 20; ++i) {
    const Batch batch = probe.sample(kBatch, rng);
    for (std::int64_t r = 0; r < batch.size; ++r) {
      const float index = batch.observations[r * batch.observation_size];
      if (index < dropped)
        return {Verdict::fail, fmt::format("sampled transition {} after {} add() calls with buffer_size {}", index,
                                           probe.fed(), kCapacity)};
      sampled.insert(index);
    }
  }
  if (sampled.size() > kCapacity)
    return {Verdict::fail,
            fmt::format("sampled {} different transitions with buffer_size {}", sampled.size(), kCapacity)};
  return {Verdict::pass, fmt::format("buffer_size {}: size() {} after {} add() calls, {} different transitions "
                                     "sampled, none from before the last wrap-around",
                                     kCapacity, kCapacity, probe.fed(), sampled.size())};
}

Outcome priorities(const Plan& plan, const Context& c) {
  Probe probe(plan, c.replay, c.n_actions);
  if (!probe.raw().uses_priorities()) return {Verdict::skip, "the buffer does not use priorities"};
  probe.feed(kFed);
  Generator rng(kCheckSeed), td(kCheckSeed + 1);
  for (int i = 0; i < 20; ++i) probe.reprioritise(probe.sample(kBatch, rng), td);
  return {Verdict::pass, "20 rounds of update_priorities() then sample() give valid batches"};
}

Outcome save_load(const Plan& plan, const Context& c) {
  Probe a(plan, c.replay, c.n_actions), b(plan, c.replay, c.n_actions);
  a.feed(kFed);
  Generator rng(kCheckSeed), td(kCheckSeed + 1);
  if (a.raw().uses_priorities())
    for (int i = 0; i < 5; ++i) a.reprioritise(a.sample(kBatch, rng), td);
  ByteWriter out;
  plugin_call(a.call("save()"), [&] { a.raw().save(out); });
  ByteReader in(out.bytes(), "the saved replay buffer");
  plugin_call(a.call("load()"), [&] {
    b.raw().load(in);
    in.finish();  // load() read every byte save() wrote
  });
  b.numbered_as(a);
  for (int round = 0; round < 2; ++round) {
    if (a.size() != b.size())
      return {Verdict::fail, fmt::format("size() is {} after load(), {} saved", b.size(), a.size())};
    for (int i = 0; i < 5; ++i) {
      Generator ga(kCheckSeed + 10 * round + i), gb = ga;
      if (!same(a.sample(kBatch, ga), b.sample(kBatch, gb)))
        return {Verdict::fail, round == 0 ? "a loaded buffer samples other batches than the saved one"
                                          : "after the same add() calls, a loaded buffer samples other batches "
                                            "than the saved one (state lost across save/load)"};
    }
    a.feed(kFed / 3), b.feed(kFed / 3);
  }
  return {Verdict::pass, fmt::format("{} bytes; the loaded buffer samples what the saved one does, before and after "
                                     "more add() calls",
                                     out.bytes().size())};
}

}  // namespace

void check_replay(const Plan& plan, Checklist& checks) {
  Context c;
  checks.check(
      "builds",
      [&] {
        c = context_of(plan);
        Probe probe(plan, c.replay, c.n_actions);
        return Outcome{Verdict::pass, fmt::format("for {} observation values, gamma {}, {} timesteps",
                                                  c.replay.observation_size, c.replay.gamma, c.replay.total_timesteps)};
      },
      /*required=*/true);
  checks.check("batches", [&] { return batches(plan, c); });
  checks.check("same generator, same batch", [&] { return same_generator(plan, c); });
  checks.check("capacity", [&] { return capacity(plan, c); });
  checks.check("priorities", [&] { return priorities(plan, c); });
  checks.check("save / load", [&] { return save_load(plan, c); });
}

}  // namespace rle::engine
