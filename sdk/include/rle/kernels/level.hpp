// The CPU levels kernels are compiled for (rle/kernels/each_level.hpp), and which one this CPU runs.
#pragma once

#include <array>
#include <bit>
#include <cstdint>
#include <cstring>
#include <type_traits>
#include <utility>
#if defined(__x86_64__)
#include <immintrin.h>
#endif

// For the functions the kernels call and the lambdas they take: inlined, so that they are compiled
// for the kernel's level.
#define RLE_INLINE inline __attribute__((always_inline))
#define RLE_LAMBDA __attribute__((always_inline))

// The level the build's own target (-march) reaches: what a single-level build compiles for.
#if defined(__AVX512F__) && defined(__AVX512BW__) && defined(__AVX512CD__) && defined(__AVX512DQ__) && \
    defined(__AVX512VL__)
#define RLE_SIMD_NATIVE_LEVEL 4
#elif defined(__AVX2__) && defined(__FMA__)
#define RLE_SIMD_NATIVE_LEVEL 3
#else
#define RLE_SIMD_NATIVE_LEVEL 1
#endif

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(RLE_NO_CPU_CLONES)
#define RLE_SIMD_LEVELS 1
#define RLE_SIMD_PICK(space, name) (::rle::simd::pick(space::v4::name, space::v3::name, space::baseline::name))
#else
#define RLE_SIMD_LEVELS 0
#define RLE_SIMD_PICK(space, name) (space::native::name)
#endif

namespace rle::simd {

// The x86-64 level of this CPU that the kernels use: 4 (x86-64-v4: AVX-512 F, BW, CD, DQ, VL),
// 3 (x86-64-v3: AVX2, FMA, BMI1/2, F16C, LZCNT, MOVBE) or 1 (the baseline), as the CPU and the
// operating system (its saved register state) support it.
inline int cpu_level() {
#if defined(__x86_64__) && defined(__GNUC__)
  static const int level = [] {
    __builtin_cpu_init();
#if defined(__clang__)
    // Clang (14, which builds the fuzz tree) knows features, not level names: the ones it can test.
    const bool v3 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && __builtin_cpu_supports("bmi") &&
                    __builtin_cpu_supports("bmi2");
    const bool v4 = v3 && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                    __builtin_cpu_supports("avx512cd") && __builtin_cpu_supports("avx512dq") &&
                    __builtin_cpu_supports("avx512vl");
#else
    const bool v3 = __builtin_cpu_supports("x86-64-v3"), v4 = __builtin_cpu_supports("x86-64-v4");
#endif
    return v4 ? 4 : v3 ? 3 : 1;
  }();
  return level;
#else
  return 1;
#endif
}

inline const char* level_name(int level) {
  return level == 4 ? "x86-64-v4 (AVX-512)" : level == 3 ? "x86-64-v3 (AVX2, FMA)" : "x86-64 baseline (SSE2)";
}

template <class T>
const T& pick(const T& v4, const T& v3, const T& baseline) {
  const int level = cpu_level();
  return level == 4 ? v4 : level == 3 ? v3 : baseline;
}

}  // namespace rle::simd
