// ReplayBuffer: stores transitions and samples training batches. Each sample carries its own
// bootstrap discount and importance weight, so n-step and prioritized buffers plug in without
// the trainer knowing: target = reward + discount * max_a Q_target(next_observation, a).
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "rle/bytes.hpp"
#include "rle/config.hpp"
#include "rle/plugin.hpp"
#include "rle/random.hpp"

namespace rle {

struct Transition {
  std::span<const float> observation;
  std::int64_t action = 0;
  double reward = 0;
  std::span<const float> next_observation;  // the last observation of the episode when it ended
  bool terminated = false;                  // no bootstrapping from next_observation
  bool truncated = false;                   // the episode ended by the time limit
};

// Row-major [size, observation_size] observations; every other field has `size` entries.
struct Batch {
  std::int64_t size = 0;
  std::int64_t observation_size = 0;
  std::vector<float> observations, next_observations;
  std::vector<std::int64_t> actions;
  std::vector<float> rewards;
  std::vector<float> discounts;  // gamma^n for a bootstrapped sample, 0 where terminated
  std::vector<float> weights;    // importance weights, 1 for uniform sampling
  std::vector<std::int64_t> indices;

  void resize(std::int64_t batch_size, std::int64_t obs_size) {
    size = batch_size;
    observation_size = obs_size;
    observations.resize(batch_size * obs_size), next_observations.resize(batch_size * obs_size);
    actions.resize(batch_size), rewards.resize(batch_size), discounts.resize(batch_size);
    weights.resize(batch_size), indices.resize(batch_size);
  }
};

struct ReplayContext {
  std::int64_t observation_size = 0;
  double gamma = 0.99;
  // The run's environment steps: the trainer adds one transition a step, so a buffer's count of
  // add() calls over this is the run's progress (prioritized replay anneals beta with it).
  std::int64_t total_timesteps = 0;
};

class ReplayBuffer {
 public:
  virtual ~ReplayBuffer() = default;
  virtual void add(const Transition& transition) = 0;
  virtual std::int64_t size() const = 0;
  // Fills `batch` with `batch_size` samples drawn with `rng`; requires size() > 0.
  virtual void sample(std::int64_t batch_size, Generator& rng, Batch& batch) = 0;
  // Prioritized buffers override both; the trainer passes |TD error| of the last batch.
  virtual bool uses_priorities() const { return false; }
  virtual void update_priorities(std::span<const std::int64_t> /*indices*/, std::span<const float> /*td_errors*/) {}
  // Checkpoints: the whole state, restored by load() into a buffer built from the same config, so
  // a resumed run samples exactly what the uninterrupted one would have.
  virtual void save(ByteWriter& out) const = 0;
  virtual void load(ByteReader& in) = 0;
};

using ReplayFactory = Factory<std::unique_ptr<ReplayBuffer>, ReplayContext>;

// A manifest entry for replay class Buffer (Buffer(const ConfigView&, const ReplayContext&)).
template <class Buffer>
constexpr rle_component replay(const char* name, const char* version, const char* description) {
  return component<std::unique_ptr<ReplayBuffer>, Buffer, ReplayContext>(Kind::replay, name, version, description);
}

}  // namespace rle
