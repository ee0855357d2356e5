// numpy-compatible random numbers: SeedSequence, PCG64 and Generator.uniform, bit for bit, so an
// environment seeded with `s` draws exactly what Gymnasium's `np_random` draws for `reset(seed=s)`.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <random>
#include <vector>

namespace rle {

// numpy.random.SeedSequence(entropy, spawn_key): hashes the entropy into a 4-word pool.
class SeedSequence {
 public:
  explicit SeedSequence(std::uint64_t entropy, std::vector<std::uint32_t> spawn_key = {});
  // SeedSequence.generate_state(n, np.uint32) and (n, np.uint64).
  std::vector<std::uint32_t> generate_state32(std::size_t n_words) const;
  std::vector<std::uint64_t> generate_state64(std::size_t n_words) const;

 private:
  std::array<std::uint32_t, 4> pool_{};
};

// numpy.random.PCG64 (XSL-RR 128/64), seeded the way numpy seeds it from a SeedSequence.
class Pcg64 {
 public:
  struct State {
    unsigned __int128 state, increment;
  };

  explicit Pcg64(const SeedSequence& seed);
  std::uint64_t next_u64();
  State state() const { return {state_, increment_}; }
  void set_state(const State& s) { state_ = s.state, increment_ = s.increment; }

 private:
  unsigned __int128 state_ = 0, increment_ = 0;
};

// numpy.random.Generator(PCG64(SeedSequence(seed))): the draws Gymnasium's envs use.
class Generator {
 public:
  explicit Generator(std::uint64_t seed) : bits_(SeedSequence(seed)) {}
  explicit Generator(const SeedSequence& seed) : bits_(seed) {}

  std::uint64_t next_u64() { return bits_.next_u64(); }
  // Generator.random(): a double in [0, 1) from the top 53 bits.
  double random() { return static_cast<double>(bits_.next_u64() >> 11) * (1.0 / 9007199254740992.0); }
  // Generator.uniform(lo, hi): lo + (hi - lo) * random().
  double uniform(double lo, double hi) { return lo + (hi - lo) * random(); }
  // An unbiased integer in [0, n), n >= 1 (Lemire's method; not numpy's `integers` stream).
  std::uint64_t below(std::uint64_t n);

  Pcg64::State state() const { return bits_.state(); }
  void set_state(const Pcg64::State& s) { bits_.set_state(s); }

 private:
  Pcg64 bits_;
};

// An environment's reset(seed), as Gymnasium's: a seed reseeds its generator; no seed continues the
// stream, except at the very first reset, which seeds it from the OS (as numpy does).
inline Generator& reseed(std::optional<Generator>& rng, std::optional<std::uint64_t> seed) {
  if (seed || !rng) rng.emplace(seed ? *seed : std::random_device{}());
  return *rng;
}

}  // namespace rle
