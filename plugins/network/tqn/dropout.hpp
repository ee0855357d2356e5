// The TQN's dropout masks: one seed per mask from LibTorch's generator (so runs stay reproducible
// and resumable through the engine's checkpoint of it), expanded with a counter-based hash by the
// kernels (level_kernels.hpp).
#pragma once

#include <ATen/CPUGeneratorImpl.h>

#include <algorithm>
#include <cstdint>
#include <limits>
#include <mutex>

namespace tqn {

// What torch::randint(INT64_MAX, {1}) draws (random64() modulo the range: its CPU kernel for
// ranges of 2^32 and more; unit-tested), without the op's dispatch.
inline std::uint64_t dropout_seed() {
  auto generator = at::detail::getDefaultCPUGenerator();
  std::lock_guard<std::mutex> lock(generator.mutex());
  return at::check_generator<at::CPUGeneratorImpl>(generator)->random64() %
         static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max());
}

// Inverted dropout of probability p: element e is kept when the seed's hash of e is below `keep`,
// and then scaled by 1 / (1 - p). Inactive at p = 0 (nothing is drawn or masked).
struct DropoutMask {
  double p = 0;
  std::uint64_t seed = 0;
  std::uint32_t lo = 0, hi = 1, keep = 0;
  float scale = 1;

  DropoutMask() = default;
  DropoutMask(std::uint64_t s, double probability)
      : p(probability),
        seed(s),
        lo(static_cast<std::uint32_t>(s)),
        hi(static_cast<std::uint32_t>(s >> 32) | 1),
        keep(static_cast<std::uint32_t>(std::min((1.0 - p) * 4294967296.0, 4294967295.0))),
        scale(p < 1 ? static_cast<float>(1.0 / (1.0 - p)) : 0.0f) {}  // p = 1: all dropped, 0 (not 0 * inf)

  // A mask of a new seed, drawn only when active.
  static DropoutMask draw(double p) { return {p > 0 ? dropout_seed() : 0, p}; }
  bool active() const { return p > 0; }
};

}  // namespace tqn
