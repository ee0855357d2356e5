// Uniform experience replay (Mnih et al. 2015): a ring buffer of the last `buffer_size`
// transitions, sampled uniformly with replacement: one-step transitions (`uniform`) or n-step
// ones (`n_step`, transitions.hpp).
#include "../transitions.hpp"

namespace {

template <bool NStep>
class UniformReplay final : public rle::ReplayBuffer {
 public:
  static constexpr const char* name = NStep ? "n_step replay" : "uniform replay";

  static rle::Keys keys() {
    rle::Keys keys{
        rle::Key("buffer_size", std::int64_t{1'000'000}, "capacity in transitions; the oldest is dropped first")
            .min(1)};
    if (NStep)
      keys.push_back(
          rle::Key("n", std::int64_t{3}, "steps per transition: rewards summed over n steps, gamma^n bootstrap")
              .min(1));
    return keys;
  }

  UniformReplay(const rle::ConfigView& config, const rle::ReplayContext& context)
      : transitions_(name, config.get_int("buffer_size"), context.observation_size, context.gamma,
                     NStep ? config.get_int("n") : 1) {}

  void add(const rle::Transition& t) override {
    transitions_.add(t, [](std::int64_t) {});
  }
  std::int64_t size() const override { return transitions_.size(); }

  void sample(std::int64_t batch_size, rle::Generator& rng, rle::Batch& batch) override {
    if (size() == 0) throw rle::Error(std::string(name) + ": sample() from an empty buffer");
    batch.resize(batch_size, transitions_.observation_size());
    for (std::int64_t b = 0; b < batch_size; ++b) {
      transitions_.copy(static_cast<std::int64_t>(rng.below(static_cast<std::uint64_t>(size()))), batch, b);
      batch.weights[b] = 1.0f;
    }
  }

  void save(rle::ByteWriter& out) const override { transitions_.save(out); }
  void load(rle::ByteReader& in) override { transitions_.load(in); }

 private:
  rle::buffers::Transitions transitions_;
};

}  // namespace

RLE_PLUGIN("uniform", "1.1.0",
           rle::replay<UniformReplay<false>>("uniform", "1.1.0",
                                             "uniform experience replay over the last buffer_size transitions"),
           rle::replay<UniformReplay<true>>(
               "n_step", "1.0.0",
               "uniform replay of n-step transitions: rewards summed over n steps, gamma^n bootstrap"))
