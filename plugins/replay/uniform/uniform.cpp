// Uniform experience replay (Mnih et al. 2015): a ring buffer of the last `buffer_size`
// transitions, sampled uniformly with replacement, one-step discount gamma.
#include <algorithm>

#include "rle/replay.hpp"

namespace {

class UniformReplay final : public rle::ReplayBuffer {
 public:
  static rle::Keys keys() {
    return {rle::Key("buffer_size", std::int64_t{1'000'000}, "capacity in transitions; the oldest is dropped first").min(1)};
  }

  UniformReplay(const rle::ConfigView& config, const rle::ReplayContext& context)
      : capacity_(config.get_int("buffer_size")), obs_size_(context.observation_size), gamma_(context.gamma) {}

  void add(const rle::Transition& t) override {
    if (static_cast<std::int64_t>(t.observation.size()) != obs_size_ ||
        static_cast<std::int64_t>(t.next_observation.size()) != obs_size_)
      throw rle::Error("uniform replay: transition observation size does not match " + std::to_string(obs_size_));
    if (size_ < capacity_) {
      // Grow on demand: a large buffer_size costs memory only once it is filled.
      observations_.insert(observations_.end(), t.observation.begin(), t.observation.end());
      next_observations_.insert(next_observations_.end(), t.next_observation.begin(), t.next_observation.end());
      actions_.push_back(t.action), rewards_.push_back(static_cast<float>(t.reward)), terminated_.push_back(t.terminated);
      ++size_;
    } else {
      std::copy(t.observation.begin(), t.observation.end(), observations_.begin() + next_ * obs_size_);
      std::copy(t.next_observation.begin(), t.next_observation.end(), next_observations_.begin() + next_ * obs_size_);
      actions_[next_] = t.action, rewards_[next_] = static_cast<float>(t.reward), terminated_[next_] = t.terminated;
    }
    next_ = (next_ + 1) % capacity_;
  }

  std::int64_t size() const override { return size_; }

  void save(rle::ByteWriter& out) const override {
    out.put(capacity_), out.put(obs_size_), out.put(size_), out.put(next_);
    out.put_vector(observations_), out.put_vector(next_observations_), out.put_vector(rewards_);
    out.put_vector(actions_), out.put_bools(terminated_);
  }

  void load(rle::ByteReader& in) override {
    if (in.get<std::int64_t>() != capacity_ || in.get<std::int64_t>() != obs_size_)
      throw rle::Error("uniform replay: the checkpoint is for another buffer_size or observation size");
    size_ = in.get<std::int64_t>(), next_ = in.get<std::int64_t>();
    observations_ = in.get_vector<float>(), next_observations_ = in.get_vector<float>();
    rewards_ = in.get_vector<float>(), actions_ = in.get_vector<std::int64_t>(), terminated_ = in.get_bools();
    const auto n = static_cast<std::size_t>(size_);
    if (size_ < 0 || size_ > capacity_ || next_ < 0 || next_ >= capacity_ || observations_.size() != n * obs_size_ ||
        next_observations_.size() != n * obs_size_ || rewards_.size() != n || actions_.size() != n ||
        terminated_.size() != n)
      throw rle::Error("uniform replay: inconsistent checkpoint state");
  }

  void sample(std::int64_t batch_size, rle::Generator& rng, rle::Batch& batch) override {
    if (size_ == 0) throw rle::Error("uniform replay: sample() from an empty buffer");
    batch.resize(batch_size, obs_size_);
    for (std::int64_t b = 0; b < batch_size; ++b) {
      const auto i = static_cast<std::int64_t>(rng.below(static_cast<std::uint64_t>(size_)));
      std::copy_n(observations_.begin() + i * obs_size_, obs_size_, batch.observations.begin() + b * obs_size_);
      std::copy_n(next_observations_.begin() + i * obs_size_, obs_size_, batch.next_observations.begin() + b * obs_size_);
      batch.actions[b] = actions_[i];
      batch.rewards[b] = rewards_[i];
      batch.discounts[b] = terminated_[i] ? 0.0f : static_cast<float>(gamma_);
      batch.weights[b] = 1.0f;
      batch.indices[b] = i;
    }
  }

 private:
  std::int64_t capacity_, obs_size_;
  double gamma_;
  std::int64_t size_ = 0, next_ = 0;
  std::vector<float> observations_, next_observations_, rewards_;
  std::vector<std::int64_t> actions_;
  std::vector<bool> terminated_;
};

}  // namespace

RLE_PLUGIN("uniform", "1.0.0",
           rle::replay<UniformReplay>("uniform", "1.0.0", "uniform experience replay over the last buffer_size transitions"))
