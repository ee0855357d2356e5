// Proportional prioritized experience replay (Schaul et al. 2016): transition i is sampled with
// probability P(i) = p_i^alpha / sum_k p_k^alpha, p_i = |TD error| + eps from its last update (a
// new transition gets the largest p seen so far, so it is replayed at least once soon), and its
// loss weighted by w_i = (N P(i))^-beta / max_batch w, beta annealed linearly from beta0 to 1 over
// the run's total_timesteps. A batch is stratified: one draw from each of batch_size equal
// segments of the priority mass (as Schaul et al. and Dopamine). n_step > 1 stores n-step
// transitions (transitions.hpp): prioritized n-step replay, as Rainbow.
#include <cmath>

#include "../sum_tree.hpp"
#include "../transitions.hpp"

namespace {

class PrioritizedReplay final : public rle::ReplayBuffer {
 public:
  static rle::Keys keys() {
    return {
        rle::Key("buffer_size", std::int64_t{1'000'000}, "capacity in transitions; the oldest is dropped first").min(1),
        rle::Key("alpha", 0.6, "priority exponent: 0 is uniform sampling").min(0),
        rle::Key("beta0", 0.4, "importance-sampling exponent at the first step, annealed linearly to 1").min(0).max(1),
        rle::Key("eps", 1e-6, "added to |TD error|, so that no transition's priority is 0").greater_than(0),
        rle::Key("n_step", std::int64_t{1}, "steps per transition (n-step returns, gamma^n bootstrap)").min(1),
    };
  }

  PrioritizedReplay(const rle::ConfigView& config, const rle::ReplayContext& context)
      : transitions_("prioritized replay", config.get_int("buffer_size"), context.observation_size, context.gamma,
                     config.get_int("n_step")),
        tree_(config.get_int("buffer_size")),
        alpha_(config.get_double("alpha")),
        beta0_(config.get_double("beta0")),
        eps_(config.get_double("eps")),
        total_timesteps_(context.total_timesteps) {}

  void add(const rle::Transition& t) override {
    transitions_.add(t, [&](std::int64_t slot) { tree_.set(slot, std::pow(max_priority_, alpha_)); });
  }
  std::int64_t size() const override { return transitions_.size(); }

  // beta0 at the first step, 1 from the last on (steps: transitions added, one a step).
  double beta() const {
    if (total_timesteps_ <= 0) return beta0_;
    const double progress =
        std::min(1.0, static_cast<double>(transitions_.added()) / static_cast<double>(total_timesteps_));
    return beta0_ + progress * (1.0 - beta0_);
  }

  void sample(std::int64_t batch_size, rle::Generator& rng, rle::Batch& batch) override {
    if (size() == 0) throw rle::Error("prioritized replay: sample() from an empty buffer");
    batch.resize(batch_size, transitions_.observation_size());
    const double total = tree_.total(), segment = total / static_cast<double>(batch_size), b_exp = beta();
    double largest = 0;
    for (std::int64_t b = 0; b < batch_size; ++b) {
      const std::int64_t i = tree_.find((static_cast<double>(b) + rng.random()) * segment);
      transitions_.copy(i, batch, b);
      const double probability = tree_.get(i) / total;
      const double weight = std::pow(static_cast<double>(size()) * probability, -b_exp);
      batch.weights[b] = static_cast<float>(weight);
      largest = std::max(largest, weight);
    }
    for (auto& w : batch.weights) w = static_cast<float>(w / largest);
  }

  bool uses_priorities() const override { return true; }
  void update_priorities(std::span<const std::int64_t> indices, std::span<const float> td_errors) override {
    if (indices.size() != td_errors.size())
      throw rle::Error("prioritized replay: " + std::to_string(indices.size()) + " indices for " +
                       std::to_string(td_errors.size()) + " TD errors");
    for (std::size_t k = 0; k < indices.size(); ++k) {
      const double p = std::abs(static_cast<double>(td_errors[k])) + eps_;
      if (indices[k] < 0 || indices[k] >= size() || !std::isfinite(p))
        throw rle::Error("prioritized replay: priority update of slot " + std::to_string(indices[k]) +
                         " with TD error " + std::to_string(td_errors[k]));
      tree_.set(indices[k], std::pow(p, alpha_));
      max_priority_ = std::max(max_priority_, p);
    }
  }

  void save(rle::ByteWriter& out) const override {
    transitions_.save(out);
    out.put(max_priority_);
    out.put_vector(tree_.leaves(size()));
  }
  void load(rle::ByteReader& in) override {
    transitions_.load(in);
    max_priority_ = in.get<double>();
    const auto leaves = in.get_vector<double>();
    if (static_cast<std::int64_t>(leaves.size()) != size() || !(max_priority_ > 0))
      throw rle::Error("prioritized replay: inconsistent checkpoint state");
    for (std::size_t i = 0; i < leaves.size(); ++i) tree_.set(static_cast<std::int64_t>(i), leaves[i]);
  }

 private:
  rle::buffers::Transitions transitions_;
  rle::buffers::SumTree tree_;
  double alpha_, beta0_, eps_;
  std::int64_t total_timesteps_;
  double max_priority_ = 1.0;
};

}  // namespace

RLE_PLUGIN("prioritized", "1.0.0",
           rle::replay<PrioritizedReplay>(
               "prioritized", "1.0.0",
               "proportional prioritized replay (Schaul et al. 2016) on a sum tree, optionally n-step"))
