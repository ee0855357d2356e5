// Deterministic vector code for plugins' hand-written kernels (the TQN's, the SDK's narrow
// layers): 16-float vectors, explicit fused multiply-adds, sums in a fixed order, and the CPU
// clones to compile them for.
#pragma once

#include <array>
#include <cstdint>
#include <cstring>
#include <type_traits>

// The CPU clones (GCC's target_clones: the loader picks one by CPU). RLE_VECTOR_CLONES, AVX2 and
// the x86-64 baseline, is for loops the compiler vectorizes; RLE_WIDE_CLONES, x86-64-v4 (AVX-512),
// v3 (AVX2 and FMA) and the baseline, for kernels written on f16 below (AVX-512 made the
// autovectorized loops slower). All clones give the same numbers: no implicit FMA contraction
// (-ffp-contract=off; fused multiply-adds are explicit, fma() below), f16's lanes each do the
// scalar code's operations (one AVX-512 register, two AVX2 or four SSE ones), and every
// reduction has one order whatever the vector width. RLE_NO_CPU_CLONES compiles for the build's
// target alone (the tests build a baseline-only TQN to check that claim against the clone a CPU
// runs).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(RLE_NO_CPU_CLONES)
#define RLE_VECTOR_CLONES __attribute__((target_clones("avx2", "default")))
#define RLE_WIDE_CLONES __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#else
#define RLE_VECTOR_CLONES
#define RLE_WIDE_CLONES
#endif
// For the loops that the clones call, and the lambdas they take: inlined, so that they are compiled
// for the clone's target (a lambda left out of line is baseline code, its fma() a libm call per
// element: 5x slower).
#define RLE_INLINE inline __attribute__((always_inline))
#define RLE_LAMBDA __attribute__((always_inline))

namespace rle::simd {

using f16 = float __attribute__((vector_size(64)));
using i16 = std::int32_t __attribute__((vector_size(64)));
using u16 = std::uint32_t __attribute__((vector_size(64)));
using f8 = float __attribute__((vector_size(32)));

// Terms generic over F = float (one element) or f16 (16 consecutive ones).
template <class F>
RLE_INLINE F load(const float* p) {
  F x;
  std::memcpy(&x, p, sizeof x);
  return x;
}
template <class F>
RLE_INLINE void store(float* p, F x) {
  std::memcpy(p, &x, sizeof x);
}
// a b + c rounded once. In the AVX2 and AVX-512 clones one instruction (per vector); the baseline
// clone calls fmaf per element, slowly, for the same numbers.
template <class F>
RLE_INLINE F fma(F a, F b, F c) {
  if constexpr (std::is_same_v<F, float>) {
    return __builtin_fmaf(a, b, c);
  } else {
    F r;
    for (int l = 0; l < 16; ++l) r[l] = __builtin_fmaf(a[l], b[l], c[l]);
    return r;
  }
}

// |x|, per lane.
template <class F>
RLE_INLINE F magnitude(F x) {
  if constexpr (std::is_same_v<F, float>) return __builtin_fabsf(x);
  else return reinterpret_cast<F>(reinterpret_cast<i16>(x) & 0x7fffffff);
}

// sum_j term(j) for j in [0, n) with 8 interleaved partial sums: a loop the compiler vectorizes
// without -ffast-math, in a fixed order (so deterministic).
template <class Term>
RLE_INLINE float sum8(std::int64_t n, Term term) {
  float acc[8] = {};
  std::int64_t j = 0;
  for (; j + 8 <= n; j += 8)
    for (int l = 0; l < 8; ++l) acc[l] += term(j + l);
  for (; j < n; ++j) acc[0] += term(j);
  return ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
}

// body(F, j) for j in [0, n), 16 at a time (F = f16) and then one at a time (F = float).
template <class Body>
RLE_INLINE void for_wide(std::int64_t n, Body body) {
  std::int64_t j = 0;
  for (; j + 16 <= n; j += 16) body(f16{}, j);
  for (; j < n; ++j) body(0.0f, j);
}

// sum_j term(F, j) for j in [0, n), the terms generic over F (a float j, or f16 with the terms
// j .. j + 15), in a fixed order: vectors of 16 terms into two 16-lane partial sums, alternately
// (two chains of one add each: one chain of two adds per vector, sum8's order, was latency-bound,
// 15% of the attention's time), those added and folded to 8 lanes, the rest one at a time into
// those 8 as sum8, and the 8 added pairwise. Every CPU clone sums in this order. sums8_wide
// takes K such sums in one pass (term returns std::array<F, K>).
template <std::size_t K, class Term>
RLE_INLINE std::array<float, K> sums8_wide(std::int64_t n, Term term) {
  std::array<f16, K> even{}, odd{};
  std::int64_t j = 0;
  for (; j + 32 <= n; j += 32) {
    const std::array<f16, K> t = term(f16{}, j), u = term(f16{}, j + 16);
    for (std::size_t k = 0; k < K; ++k) even[k] += t[k], odd[k] += u[k];
  }
  if (j + 16 <= n) {
    const std::array<f16, K> t = term(f16{}, j);
    for (std::size_t k = 0; k < K; ++k) even[k] += t[k];
    j += 16;
  }
  float acc[K][8];
  for (std::size_t k = 0; k < K; ++k) {
    const f16 both = even[k] + odd[k];
    const f8 folded = __builtin_shufflevector(both, both, 0, 1, 2, 3, 4, 5, 6, 7) +
                      __builtin_shufflevector(both, both, 8, 9, 10, 11, 12, 13, 14, 15);
    std::memcpy(acc[k], &folded, sizeof folded);
  }
  for (; j + 8 <= n; j += 8)
    for (int l = 0; l < 8; ++l) {
      const std::array<float, K> t = term(0.0f, j + l);
      for (std::size_t k = 0; k < K; ++k) acc[k][l] += t[k];
    }
  for (; j < n; ++j) {
    const std::array<float, K> t = term(0.0f, j);
    for (std::size_t k = 0; k < K; ++k) acc[k][0] += t[k];
  }
  std::array<float, K> out;
  for (std::size_t k = 0; k < K; ++k) {
    const float* a = acc[k];
    out[k] = ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]));
  }
  return out;
}

template <class Term>
RLE_INLINE float sum8_wide(std::int64_t n, Term term) {
  return sums8_wide<1>(n, [&](auto f, std::int64_t j) RLE_LAMBDA { return std::array{term(f, j)}; })[0];
}

RLE_INLINE float dot8(const float* a, const float* b, std::int64_t n) {
  return sum8(n, [&](std::int64_t j) RLE_LAMBDA { return a[j] * b[j]; });
}

// sum_k x[k] m[k * stride] over k in [0, K), K >= 1, for one element (F = float) or 16
// consecutive ones (f16): fused multiply-adds in order of k.
template <class F>
RLE_INLINE F column_sum(const float* x, const float* m, std::int64_t K, std::int64_t stride) {
  F s = x[0] * load<F>(m);
  for (std::int64_t k = 1; k < K; ++k) s = fma(F{} + x[k], load<F>(m + k * stride), s);
  return s;
}

// <a, b> over n elements, in sums8_wide's order.
RLE_INLINE float dot(const float* a, const float* b, std::int64_t n) {
  return sum8_wide(n, [&](auto f, std::int64_t j) RLE_LAMBDA {
    using F = decltype(f);
    return load<F>(a + j) * load<F>(b + j);
  });
}

}  // namespace rle::simd
