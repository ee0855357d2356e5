// LibTorch's CPU tensors from a cache of freed blocks, by size: a training step allocates the same
// few hundred tensors every step (activations, gradients, the TQN's attention numerators), and
// glibc's malloc and free, with the consolidation that large blocks trigger after small frees,
// were a share of a TQN step that perf could see (docs/performance.md). Blocks of a freed size
// are handed out again as they are, never
// returned to the system while the cache is under its bound; numbers do not depend on addresses,
// so runs do not change (a run's records are byte-identical with the cache and without).
#pragma once

#include <cstddef>

namespace rle::engine {

// Makes the cache LibTorch's CPU allocator, once per process; later calls do nothing. Not under
// AddressSanitizer, whose checks of use after free a cache would hide.
void install_block_cache();

// Bytes in freed blocks waiting to be reused, their headers included.
std::size_t block_cache_bytes();

}  // namespace rle::engine
