// Compiles a kernel file once per x86-64 level, and picks the level of the CPU that runs it:
//
//   #define RLE_KERNELS_FILE "my_kernels.hpp"   // kernels on rle::simd's types, in my::RLE_SIMD_NS
//   #include "rle/kernels/each_level.hpp"       // defines my::v4::..., my::v3::..., my::baseline::...
//   ... RLE_SIMD_PICK(my, table)                // my::v4::table on an AVX-512 CPU, and so on
//
// The levels are x86-64-v4 (AVX-512), x86-64-v3 (AVX2 and FMA) and the x86-64 baseline (SSE2), each
// compiled under `#pragma GCC target` with the level's instruction sets (and no other option, so
// that LibTorch's and the standard library's inline functions still inline into the kernels), as
// Highway's foreach_target does. Kernel files include no header themselves: a header first included
// inside a region would be compiled for that level's CPU and its inline functions shared with code
// that runs on any CPU. rle/kernels/simd.hpp is included for each level before the file.
//
// With RLE_NO_CPU_CLONES defined, or a compiler other than GCC, or a CPU other than x86-64, the file
// is compiled once, for the build's own target (-march), in namespace `native`: the tests build
// plugins that way for one level alone and compare their numbers with the dispatched build's.
#ifndef RLE_KERNELS_FILE
#error "define RLE_KERNELS_FILE, the kernel file to compile for each level, before including rle/kernels/each_level.hpp"
#endif

#include "rle/kernels/level.hpp"

#if RLE_SIMD_LEVELS
#pragma GCC push_options
#pragma GCC target("avx512f,avx512bw,avx512cd,avx512dq,avx512vl,avx2,fma,bmi,bmi2,f16c,lzcnt,movbe,popcnt,sse4.2")
#define RLE_SIMD_LEVEL 4
#define RLE_SIMD_NS v4
#include "rle/kernels/simd.hpp"
#include RLE_KERNELS_FILE
#undef RLE_SIMD_LEVEL
#undef RLE_SIMD_NS
#pragma GCC pop_options

#pragma GCC push_options
#pragma GCC target("avx2,fma,bmi,bmi2,f16c,lzcnt,movbe,popcnt,sse4.2")
#define RLE_SIMD_LEVEL 3
#define RLE_SIMD_NS v3
#include "rle/kernels/simd.hpp"
#include RLE_KERNELS_FILE
#undef RLE_SIMD_LEVEL
#undef RLE_SIMD_NS
#pragma GCC pop_options

#define RLE_SIMD_LEVEL 1
#define RLE_SIMD_NS baseline
#include "rle/kernels/simd.hpp"
#include RLE_KERNELS_FILE
#undef RLE_SIMD_LEVEL
#undef RLE_SIMD_NS
#else
#define RLE_SIMD_LEVEL RLE_SIMD_NATIVE_LEVEL
#define RLE_SIMD_NS native
#include "rle/kernels/simd.hpp"
#include RLE_KERNELS_FILE
#undef RLE_SIMD_LEVEL
#undef RLE_SIMD_NS
#endif

#undef RLE_KERNELS_FILE
