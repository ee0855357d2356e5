// The transitions every replay plugin stores: a ring buffer of the last `capacity` n-step
// transitions (Sutton and Barto 7.1; SB3's n_steps, Dopamine's update_horizon), folded as they
// arrive. add() keeps the current episode's last n transitions; once it has n, it stores the
// oldest's n-step transition
//   (s_t, a_t, R = sum_{k < n} gamma^k r_{t+k}, s_{t+n}, discount gamma^n),
// and when the episode ends (terminated or truncated) every pending one, with the steps left
// (m < n: gamma^m). A transition whose sum reaches a terminal step gets discount 0; a truncation
// bootstraps from the episode's last observation (the trainer marks it terminated when
// agent.bootstrap_on_truncation is false). n = 1 is the one-step transition.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <deque>
#include <string>
#include <vector>

#include "rle/replay.hpp"

namespace rle::buffers {

class Transitions {
 public:
  Transitions(std::string owner, std::int64_t capacity, std::int64_t observation_size, double gamma, std::int64_t n)
      : owner_(std::move(owner)), capacity_(capacity), obs_size_(observation_size), gamma_(gamma), n_(n) {}

  // Adds a step; calls stored(slot) for each n-step transition it stores, oldest first.
  template <class Stored>
  void add(const Transition& t, Stored stored) {
    if (static_cast<std::int64_t>(t.observation.size()) != obs_size_ ||
        static_cast<std::int64_t>(t.next_observation.size()) != obs_size_)
      throw Error(owner_ + ": transition observation size does not match " + std::to_string(obs_size_));
    pending_.push_back({{t.observation.begin(), t.observation.end()}, t.action, t.reward});
    const bool ends = t.terminated || t.truncated;
    if (static_cast<std::int64_t>(pending_.size()) == n_ || ends) stored(store_oldest(t));
    if (ends) {
      while (!pending_.empty()) stored(store_oldest(t));
    }
    ++added_;
  }

  std::int64_t size() const { return size_; }
  std::int64_t capacity() const { return capacity_; }
  std::int64_t observation_size() const { return obs_size_; }
  // Steps added so far: the run's steps, since the trainer adds one a step.
  std::int64_t added() const { return added_; }

  // Slot i's transition into row b of batch (resized by the caller).
  void copy(std::int64_t i, Batch& batch, std::int64_t b) const {
    std::copy_n(observations_.begin() + i * obs_size_, obs_size_, batch.observations.begin() + b * obs_size_);
    std::copy_n(next_observations_.begin() + i * obs_size_, obs_size_, batch.next_observations.begin() + b * obs_size_);
    batch.actions[b] = actions_[i];
    batch.rewards[b] = rewards_[i];
    batch.discounts[b] = discounts_[i];
    batch.indices[b] = i;
  }

  void save(ByteWriter& out) const {
    out.put(capacity_), out.put(obs_size_), out.put(n_), out.put(size_), out.put(next_), out.put(added_);
    out.put_vector(observations_), out.put_vector(next_observations_), out.put_vector(rewards_);
    out.put_vector(discounts_), out.put_vector(actions_);
    out.put<std::uint64_t>(pending_.size());
    for (const auto& p : pending_) out.put_vector(p.observation), out.put(p.action), out.put(p.reward);
  }

  void load(ByteReader& in) {
    if (in.get<std::int64_t>() != capacity_ || in.get<std::int64_t>() != obs_size_ || in.get<std::int64_t>() != n_)
      throw Error(owner_ + ": the checkpoint is for another buffer_size, observation size or n");
    size_ = in.get<std::int64_t>(), next_ = in.get<std::int64_t>(), added_ = in.get<std::int64_t>();
    observations_ = in.get_vector<float>(), next_observations_ = in.get_vector<float>(),
    rewards_ = in.get_vector<float>();
    discounts_ = in.get_vector<float>(), actions_ = in.get_vector<std::int64_t>();
    const auto pending = in.get<std::uint64_t>();
    if (pending >= static_cast<std::uint64_t>(n_)) fail();
    pending_.clear();
    for (std::uint64_t k = 0; k < pending; ++k) {
      Step s{in.get_vector<float>(), in.get<std::int64_t>(), in.get<double>()};
      if (static_cast<std::int64_t>(s.observation.size()) != obs_size_) fail();
      pending_.push_back(std::move(s));
    }
    const auto n = static_cast<std::size_t>(size_);
    if (size_ < 0 || size_ > capacity_ || next_ < 0 || next_ >= capacity_ || added_ < size_ ||
        observations_.size() != n * obs_size_ || next_observations_.size() != n * obs_size_ || rewards_.size() != n ||
        discounts_.size() != n || actions_.size() != n)
      fail();
  }

 private:
  struct Step {
    std::vector<float> observation;
    std::int64_t action;
    double reward;
  };

  [[noreturn]] void fail() const { throw Error(owner_ + ": inconsistent checkpoint state"); }

  // Stores the oldest pending step's transition, up to `newest` (the step just added); returns its slot.
  std::int64_t store_oldest(const Transition& newest) {
    double sum = 0, discount = 1;
    for (const auto& s : pending_) sum += discount * s.reward, discount *= gamma_;
    const Step& oldest = pending_.front();
    const float stored_discount = newest.terminated ? 0.0f : static_cast<float>(discount);
    const std::int64_t slot = next_;
    if (size_ < capacity_) {
      // Grow on demand: a large buffer_size costs memory only once it is filled.
      observations_.insert(observations_.end(), oldest.observation.begin(), oldest.observation.end());
      next_observations_.insert(next_observations_.end(), newest.next_observation.begin(),
                                newest.next_observation.end());
      actions_.push_back(oldest.action), rewards_.push_back(static_cast<float>(sum)),
          discounts_.push_back(stored_discount);
      ++size_;
    } else {
      std::copy(oldest.observation.begin(), oldest.observation.end(), observations_.begin() + slot * obs_size_);
      std::copy(newest.next_observation.begin(), newest.next_observation.end(),
                next_observations_.begin() + slot * obs_size_);
      actions_[slot] = oldest.action, rewards_[slot] = static_cast<float>(sum), discounts_[slot] = stored_discount;
    }
    next_ = (next_ + 1) % capacity_;
    pending_.pop_front();
    return slot;
  }

  std::string owner_;
  std::int64_t capacity_, obs_size_;
  double gamma_;
  std::int64_t n_;
  std::int64_t size_ = 0, next_ = 0, added_ = 0;
  std::vector<float> observations_, next_observations_, rewards_, discounts_;
  std::vector<std::int64_t> actions_;
  std::deque<Step> pending_;
};

}  // namespace rle::buffers
