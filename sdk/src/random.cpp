#include "rle/random.hpp"

namespace rle {
namespace {

// Constants of numpy/random/bit_generator.pyx (SeedSequence).
constexpr std::uint32_t kInitA = 0x43b0d7e5, kMultA = 0x931e8875;
constexpr std::uint32_t kInitB = 0x8b51f9dd, kMultB = 0x58f38ded;
constexpr std::uint32_t kMixMultL = 0xca01f9dd, kMixMultR = 0x4973f715;
constexpr int kXShift = 16;

struct HashMix {
  std::uint32_t constant = kInitA;
  std::uint32_t operator()(std::uint32_t value) {
    value ^= constant;
    constant *= kMultA;
    value *= constant;
    return value ^ (value >> kXShift);
  }
};

std::uint32_t mix(std::uint32_t x, std::uint32_t y) {
  std::uint32_t result = kMixMultL * x - kMixMultR * y;
  return result ^ (result >> kXShift);
}

// An integer as numpy's _coerce_to_uint32_array sees it: little-endian 32-bit words, 0 -> [0].
std::vector<std::uint32_t> words_of(std::uint64_t value) {
  std::vector<std::uint32_t> words{static_cast<std::uint32_t>(value)};
  if (value >> 32) words.push_back(static_cast<std::uint32_t>(value >> 32));
  return words;
}

constexpr unsigned __int128 kPcgMultiplier =
    (static_cast<unsigned __int128>(0x2360ed051fc65da4ULL) << 64) | 0x4385df649fccf645ULL;

}  // namespace

SeedSequence::SeedSequence(std::uint64_t entropy, std::vector<std::uint32_t> spawn_key) {
  std::vector<std::uint32_t> data = words_of(entropy);
  if (!spawn_key.empty()) {
    if (data.size() < pool_.size()) data.resize(pool_.size(), 0);
    data.insert(data.end(), spawn_key.begin(), spawn_key.end());
  }
  HashMix hash;
  for (std::size_t i = 0; i < pool_.size(); ++i) pool_[i] = hash(i < data.size() ? data[i] : 0);
  for (std::size_t src = 0; src < pool_.size(); ++src)
    for (std::size_t dst = 0; dst < pool_.size(); ++dst)
      if (src != dst) pool_[dst] = mix(pool_[dst], hash(pool_[src]));
  for (std::size_t src = pool_.size(); src < data.size(); ++src)
    for (std::size_t dst = 0; dst < pool_.size(); ++dst) pool_[dst] = mix(pool_[dst], hash(data[src]));
}

std::vector<std::uint32_t> SeedSequence::generate_state32(std::size_t n_words) const {
  std::vector<std::uint32_t> state(n_words);
  std::uint32_t constant = kInitB;
  for (std::size_t i = 0; i < n_words; ++i) {
    std::uint32_t value = pool_[i % pool_.size()] ^ constant;
    constant *= kMultB;
    value *= constant;
    state[i] = value ^ (value >> kXShift);
  }
  return state;
}

std::vector<std::uint64_t> SeedSequence::generate_state64(std::size_t n_words) const {
  auto words = generate_state32(2 * n_words);
  std::vector<std::uint64_t> state(n_words);
  for (std::size_t i = 0; i < n_words; ++i)
    state[i] = static_cast<std::uint64_t>(words[2 * i]) | (static_cast<std::uint64_t>(words[2 * i + 1]) << 32);
  return state;
}

Pcg64::Pcg64(const SeedSequence& seed) {
  // numpy: pcg64_set_seed(state, seed = val[0:2], inc = val[2:4]), word 0 the high half.
  auto v = seed.generate_state64(4);
  auto initstate = (static_cast<unsigned __int128>(v[0]) << 64) | v[1];
  auto initseq = (static_cast<unsigned __int128>(v[2]) << 64) | v[3];
  increment_ = (initseq << 1) | 1;
  state_ = 0;
  next_u64();
  state_ += initstate;
  next_u64();
}

std::uint64_t Pcg64::next_u64() {
  state_ = state_ * kPcgMultiplier + increment_;
  auto x = static_cast<std::uint64_t>(state_ >> 64) ^ static_cast<std::uint64_t>(state_);
  unsigned rotation = static_cast<unsigned>(state_ >> 122);
  return (x >> rotation) | (x << ((64 - rotation) & 63));
}

std::uint64_t Generator::below(std::uint64_t n) {
  auto product = static_cast<unsigned __int128>(next_u64()) * n;
  auto low = static_cast<std::uint64_t>(product);
  if (low < n) {
    const std::uint64_t threshold = -n % n;
    while (low < threshold) {
      product = static_cast<unsigned __int128>(next_u64()) * n;
      low = static_cast<std::uint64_t>(product);
    }
  }
  return static_cast<std::uint64_t>(product >> 64);
}

}  // namespace rle
