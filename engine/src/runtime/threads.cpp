#include "runtime/threads.hpp"

#include <algorithm>

#include <dlfcn.h>
#include <malloc.h>
#include <sched.h>

#include <ATen/Parallel.h>

#include "runtime/block_cache.hpp"

namespace rle::engine {

void configure_torch(int threads) {
  // Tensors of a few hundred KiB (attention weights, batches) would each be a fresh mmap and a
  // round of page faults; keeping freed memory in the heap makes them reuse it.
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 512 << 20);
  install_block_cache();
  at::set_num_threads(threads);
  // Debian's LibTorch calls the system BLAS; OpenBLAS keeps its own thread pool.
  using SetThreads = void (*)(int);
  if (auto set = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) set(threads);
}

int allowed_cores() {
  cpu_set_t set;
  if (sched_getaffinity(0, sizeof(set), &set) != 0) return 1;
  return std::max(1, CPU_COUNT(&set));
}

}  // namespace rle::engine
