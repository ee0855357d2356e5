// A template replay plugin: Mnih et al. (2015)'s experience replay. A FIFO ring buffer keeps the
// last `buffer_size` transitions (s, a, r, s', terminated); sample() draws a batch uniformly with
// replacement. Each sample carries the discount of the trainer's target
//   y = r + discount * max_a Q_target(s', a),   discount = gamma, or 0 where the episode terminated
// (a time-limit truncation still bootstraps), and importance weight 1. Copy this file to start your
// own buffer.
#include <algorithm>
#include <string>
#include <vector>

#include "rle/replay.hpp"

namespace {

class MyReplay final : public rle::ReplayBuffer {
 public:
  static rle::Keys keys() {
    return {
        rle::Key("buffer_size", std::int64_t{100'000}, "capacity in transitions; the oldest is dropped first").min(1)};
  }

  // The whole buffer is allocated here: buffer_size * observation_size floats, twice.
  MyReplay(const rle::ConfigView& config, const rle::ReplayContext& context)
      : capacity_(config.get_int("buffer_size")),
        obs_size_(context.observation_size),
        gamma_(static_cast<float>(context.gamma)),
        observations_(capacity_ * obs_size_),
        next_observations_(capacity_ * obs_size_),
        actions_(capacity_),
        rewards_(capacity_),
        terminated_(capacity_) {}

  void add(const rle::Transition& t) override {
    if (std::ssize(t.observation) != obs_size_ || std::ssize(t.next_observation) != obs_size_)
      throw rle::Error("my_replay: a transition's observation size is not " + std::to_string(obs_size_));
    std::ranges::copy(t.observation, observations_.begin() + next_ * obs_size_);
    std::ranges::copy(t.next_observation, next_observations_.begin() + next_ * obs_size_);
    actions_[next_] = t.action;
    rewards_[next_] = static_cast<float>(t.reward);
    terminated_[next_] = t.terminated;
    next_ = (next_ + 1) % capacity_;  // the slot of the oldest transition once the buffer is full
    size_ = std::min(size_ + 1, capacity_);
  }

  std::int64_t size() const override { return size_; }

  // Draws only from `rng`, the engine's replay stream, so a seed (and a checkpoint) fixes every batch.
  void sample(std::int64_t batch_size, rle::Generator& rng, rle::Batch& batch) override {
    if (size_ == 0) throw rle::Error("my_replay: sample() from an empty buffer");
    batch.resize(batch_size, obs_size_);
    for (std::int64_t b = 0; b < batch_size; ++b) {
      const auto i = static_cast<std::int64_t>(rng.below(static_cast<std::uint64_t>(size_)));
      std::copy_n(observations_.begin() + i * obs_size_, obs_size_, batch.observations.begin() + b * obs_size_);
      std::copy_n(next_observations_.begin() + i * obs_size_, obs_size_,
                  batch.next_observations.begin() + b * obs_size_);
      batch.actions[b] = actions_[i];
      batch.rewards[b] = rewards_[i];
      batch.discounts[b] = terminated_[i] ? 0.0f : gamma_;
      batch.weights[b] = 1.0f;
      batch.indices[b] = i;
    }
  }

  // Checkpoints: everything sample() depends on, so a resumed run draws the batches the
  // uninterrupted one would have. load() runs on a buffer built from the same config.
  void save(rle::ByteWriter& out) const override {
    out.put(capacity_), out.put(obs_size_), out.put(size_), out.put(next_);
    out.put_vector(observations_), out.put_vector(next_observations_), out.put_vector(actions_);
    out.put_vector(rewards_), out.put_vector(terminated_);
  }

  void load(rle::ByteReader& in) override {
    if (in.get<std::int64_t>() != capacity_ || in.get<std::int64_t>() != obs_size_)
      throw rle::Error("my_replay: the checkpoint is for another buffer_size or observation size");
    size_ = in.get<std::int64_t>(), next_ = in.get<std::int64_t>();
    observations_ = in.get_vector<float>(), next_observations_ = in.get_vector<float>();
    actions_ = in.get_vector<std::int64_t>(), rewards_ = in.get_vector<float>();
    terminated_ = in.get_vector<std::uint8_t>();
    const auto n = static_cast<std::size_t>(capacity_);
    if (size_ < 0 || size_ > capacity_ || next_ < 0 || next_ >= capacity_ || observations_.size() != n * obs_size_ ||
        next_observations_.size() != n * obs_size_ || actions_.size() != n || rewards_.size() != n ||
        terminated_.size() != n)
      throw rle::Error("my_replay: inconsistent checkpoint state");
  }

 private:
  std::int64_t capacity_, obs_size_;
  float gamma_;
  std::int64_t size_ = 0, next_ = 0;  // transitions stored; the slot the next one goes to
  std::vector<float> observations_, next_observations_;
  std::vector<std::int64_t> actions_;
  std::vector<float> rewards_;
  std::vector<std::uint8_t> terminated_;
};

}  // namespace

// The entry point: plugin name and version, then one entry per component it provides.
RLE_PLUGIN("my_replay", "0.1.0",
           rle::replay<MyReplay>("my_replay", "0.1.0", "a FIFO ring buffer sampled uniformly (rle plugin template)"))
