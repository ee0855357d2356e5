// Which BLAS LibTorch's matrix products run on (Debian's LibTorch calls the system libblas.so.3),
// and its kernels.
#pragma once

#include <string>

namespace rle::engine {

// OpenBLAS picks its kernels once, when it is loaded, from OPENBLAS_CORETYPE or its own CPU
// detection. Debian 12's OpenBLAS 0.3.21 does not know recent AVX-512 CPUs (AMD Zen 4 and 5 among
// them) and falls back to its AVX2 kernels, which run these networks' matrix products markedly
// slower than its AVX-512 ones (docs/performance.md). So when the CPU and OS
// support AVX-512, OPENBLAS_CORETYPE is unset and OpenBLAS chose AVX2 kernels, this sets
// OPENBLAS_CORETYPE=SKYLAKEX and re-executes the engine with the same arguments; it returns
// otherwise (including when the re-execution fails). Setting OPENBLAS_CORETYPE keeps the user's choice.
void select_blas_kernels(char** argv);

// E.g. "OpenBLAS 0.3.21 DYNAMIC_ARCH NO_AFFINITY SkylakeX MAX_THREADS=64 (SkylakeX kernels)", or
// "not OpenBLAS" (e.g. the reference BLAS, which is far slower).
std::string blas_description();

}  // namespace rle::engine
