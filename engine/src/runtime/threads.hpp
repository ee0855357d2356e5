// How the process runs LibTorch: its threads, OpenBLAS's, and where tensors' memory comes from.
#pragma once

namespace rle::engine {

// `threads` intra-op threads for LibTorch and OpenBLAS (one per run by default: runs go in
// parallel processes instead); freed memory stays in the heap and LibTorch's CPU tensors come
// from the block cache (runtime/block_cache.hpp). Call once, before any network is built.
void configure_torch(int threads);

// The cores this process may run on (its CPU affinity, as taskset and SLURM set it), at least 1.
int allowed_cores();

}  // namespace rle::engine
