// Deterministic vector code for hand-written kernels, for one x86-64 level: rle/kernels/
// each_level.hpp includes this once per level it compiles (RLE_SIMD_LEVEL 4: AVX-512, 3: AVX2 and
// FMA, 1: the x86-64 baseline's SSE2), each into its own namespace rle::simd::RLE_SIMD_NS.
//
// The types are 16 lanes wide on every level: f16 (float), u16 (uint32) and m16 (a lane mask),
// held as one AVX-512 register, two AVX2 ones or four SSE2 ones, so that the compiler never has to
// split a vector wider than the machine's (GCC does that lane by lane through the stack). Every
// lane does what the scalar code (F = float) does: fused multiply-adds are explicit (the FMA
// instruction on x86-64-v3 and v4; the baseline has none and rounds the product and the sum
// separately: below), nothing is contracted (plugins build with -ffp-contract=off), and every
// reduction has one order whatever the width. So v4 and v3 give the same numbers, bit for bit, and
// the baseline its own, the same on every baseline CPU; the tests compare the levels' builds of
// the TQN and the MLP.
//
// Kernel code is generic over F = float (one element) or f16 (16 consecutive ones): load<F>,
// store, fma, select (for the vector `?:`), comparisons, arithmetic with floats on either side.
#ifndef RLE_SIMD_LEVEL
#error "rle/kernels/simd.hpp is included by rle/kernels/each_level.hpp, once per CPU level"
#endif

// Once per level, however many kernel files a translation unit compiles.
#if RLE_SIMD_LEVEL == 4 && !defined(RLE_SIMD_HAVE_4)
#define RLE_SIMD_HAVE_4
#define RLE_SIMD_DEFINE
#elif RLE_SIMD_LEVEL == 3 && !defined(RLE_SIMD_HAVE_3)
#define RLE_SIMD_HAVE_3
#define RLE_SIMD_DEFINE
#elif RLE_SIMD_LEVEL == 1 && !defined(RLE_SIMD_HAVE_1)
#define RLE_SIMD_HAVE_1
#define RLE_SIMD_DEFINE
#endif

#ifdef RLE_SIMD_DEFINE
#undef RLE_SIMD_DEFINE

namespace rle::simd::RLE_SIMD_NS {

inline constexpr int level = RLE_SIMD_LEVEL;
// One machine register of the level, and how many of them make 16 lanes.
inline constexpr int register_bytes = level == 4 ? 64 : level == 3 ? 32 : 16;
inline constexpr int parts = 64 / register_bytes, part_lanes = register_bytes / 4;
using fpart = float __attribute__((vector_size(register_bytes)));
using ipart = std::int32_t __attribute__((vector_size(register_bytes)));
using upart = std::uint32_t __attribute__((vector_size(register_bytes)));

struct f16 {
  fpart part[parts];
};
struct u16 {
  upart part[parts];
};
struct m16 {  // all ones in a lane where true, else 0: what a vector comparison gives
  ipart part[parts];
};

// r.part[k] = op(v.part[k]...) for every register k, unrolled.
template <class R, class Op, class... V>
RLE_INLINE R each(Op op, const V&... v) {
  R r;
  auto at = [&](int k) RLE_LAMBDA { r.part[k] = op(v.part[k]...); };
  [&]<int... k>(std::integer_sequence<int, k...>) RLE_LAMBDA { (at(k), ...); }
  (std::make_integer_sequence<int, parts>{});
  return r;
}

RLE_INLINE f16 splat(float x) {
  return each<f16>([&](fpart z) RLE_LAMBDA { return z + x; }, f16{});
}

// Arithmetic: f16 with f16, or with a float on either side (the scalar broadcast to every lane,
// as GCC's vector extensions do).
#define RLE_SIMD_ARITHMETIC(op)                                                 \
  RLE_INLINE f16 operator op(f16 a, f16 b) {                                    \
    return each<f16>([](fpart x, fpart y) RLE_LAMBDA { return x op y; }, a, b); \
  }                                                                             \
  RLE_INLINE f16 operator op(f16 a, float s) {                                  \
    return each<f16>([s](fpart x) RLE_LAMBDA { return x op s; }, a);            \
  }                                                                             \
  RLE_INLINE f16 operator op(float s, f16 b) {                                  \
    return each<f16>([s](fpart y) RLE_LAMBDA { return s op y; }, b);            \
  }                                                                             \
  RLE_INLINE f16& operator op##=(f16& a, f16 b) { return a = a op b; }
RLE_SIMD_ARITHMETIC(+)
RLE_SIMD_ARITHMETIC(-)
RLE_SIMD_ARITHMETIC(*)
RLE_SIMD_ARITHMETIC(/)
#undef RLE_SIMD_ARITHMETIC
RLE_INLINE f16 operator-(f16 a) {
  return each<f16>([](fpart x) RLE_LAMBDA { return -x; }, a);
}

#define RLE_SIMD_COMPARISON(op)                                                 \
  RLE_INLINE m16 operator op(f16 a, f16 b) {                                    \
    return each<m16>([](fpart x, fpart y) RLE_LAMBDA { return x op y; }, a, b); \
  }                                                                             \
  RLE_INLINE m16 operator op(f16 a, float s) {                                  \
    return each<m16>([s](fpart x) RLE_LAMBDA { return x op s; }, a);            \
  }
RLE_SIMD_COMPARISON(<)
RLE_SIMD_COMPARISON(>)
#undef RLE_SIMD_COMPARISON

// The lanes of a where m, else of b (the vector `m ? a : b`); for F = float, the scalar one.
RLE_INLINE f16 select(m16 m, f16 a, f16 b) {
  return each<f16>([](ipart k, fpart x, fpart y) RLE_LAMBDA { return k ? x : y; }, m, a, b);
}
RLE_INLINE float select(bool m, float a, float b) { return m ? a : b; }

// Unsigned 32-bit lanes, for counter-based hashes (dropout masks): wrap-around arithmetic.
RLE_INLINE u16 operator^(u16 a, u16 b) {
  return each<u16>([](upart x, upart y) RLE_LAMBDA { return x ^ y; }, a, b);
}
RLE_INLINE u16 operator^(u16 a, std::uint32_t s) {
  return each<u16>([s](upart x) RLE_LAMBDA { return x ^ s; }, a);
}
RLE_INLINE u16 operator*(u16 a, std::uint32_t s) {
  return each<u16>([s](upart x) RLE_LAMBDA { return x * s; }, a);
}
RLE_INLINE u16 operator+(u16 a, std::uint32_t s) {
  return each<u16>([s](upart x) RLE_LAMBDA { return x + s; }, a);
}
RLE_INLINE u16 operator>>(u16 a, int s) {
  return each<u16>([s](upart x) RLE_LAMBDA { return x >> s; }, a);
}
RLE_INLINE m16 operator<(u16 a, std::uint32_t s) {
  return each<m16>([s](upart x) RLE_LAMBDA { return x < s; }, a);
}
// first, first + 1, ..., first + 15: a constant vector plus a broadcast per register (setting the
// lanes one by one costs an instruction each).
template <int... l>
RLE_INLINE upart lanes_from(std::uint32_t first, std::integer_sequence<int, l...>) {
  return upart{static_cast<std::uint32_t>(l)...} + first;
}
RLE_INLINE u16 iota(std::uint32_t first) {
  u16 r;
  for (int k = 0; k < parts; ++k)
    r.part[k] =
        lanes_from(first + static_cast<std::uint32_t>(k * part_lanes), std::make_integer_sequence<int, part_lanes>{});
  return r;
}

// 16 consecutive floats (F = f16) or one (float) from memory, and back: register by register, so
// that the compiler moves each with one instruction, never through the stack.
template <class F>
RLE_INLINE F load(const float* p) {
  if constexpr (std::is_same_v<F, float>) {
    return *p;
  } else {
    F x;
    for (int k = 0; k < parts; ++k) std::memcpy(&x.part[k], p + k * part_lanes, register_bytes);
    return x;
  }
}
// 16 lanes of *p (F = f16), or *p: a broadcast from memory, which the vector FMAs of x86 take as an
// operand (F{} + x broadcasts 0 + x: an add and a shuffle, since 0 + -0 is +0).
template <class F>
RLE_INLINE F broadcast(const float* p) {
  if constexpr (std::is_same_v<F, float>) {
    return *p;
  } else {
    F x;
    for (int k = 0; k < parts; ++k) {
#if RLE_SIMD_LEVEL == 4
      x.part[k] = fpart(_mm512_set1_ps(*p));
#elif RLE_SIMD_LEVEL == 3
      x.part[k] = fpart(_mm256_set1_ps(*p));
#elif defined(__SSE2__)
      x.part[k] = fpart(_mm_set1_ps(*p));
#else
      for (int l = 0; l < part_lanes; ++l) x.part[k][l] = *p;
#endif
    }
    return x;
  }
}
RLE_INLINE void store(float* p, float x) { *p = x; }
RLE_INLINE void store(float* p, f16 x) {
  for (int k = 0; k < parts; ++k) std::memcpy(p + k * part_lanes, &x.part[k], register_bytes);
}

// |x|, per lane.
RLE_INLINE float magnitude(float x) { return __builtin_fabsf(x); }
RLE_INLINE f16 magnitude(f16 x) {
  return each<f16>([](fpart v) RLE_LAMBDA { return reinterpret_cast<fpart>(reinterpret_cast<ipart>(v) & 0x7fffffff); },
                   x);
}

// 2^n for integral n in [-126, 127].
RLE_INLINE float pow2(float n) { return std::bit_cast<float>((static_cast<std::int32_t>(n) + 127) << 23); }
RLE_INLINE f16 pow2(f16 n) {
  return each<f16>(
      [](fpart v) RLE_LAMBDA { return reinterpret_cast<fpart>((__builtin_convertvector(v, ipart) + 127) << 23); }, n);
}

#if RLE_SIMD_LEVEL == 1 && defined(__SSE2__)
// The x86-64 baseline has no FMA instruction: a b + c with the product and the sum each rounded
// (mulps, addps). An exact emulation costs about twenty instructions per four lanes, which made
// the baseline's networks an order of magnitude slower than its BLAS; so the baseline's numbers
// are its own (the same on every baseline CPU), not the FMA levels'.
RLE_INLINE float fma(float a, float b, float c) { return a * b + c; }
RLE_INLINE f16 fma(f16 a, f16 b, f16 c) {
  return each<f16>([](fpart x, fpart y, fpart z) RLE_LAMBDA { return x * y + z; }, a, b, c);
}
#elif RLE_SIMD_LEVEL == 1  // not x86: the FMA instruction of the build's target, lane by lane
RLE_INLINE float fma(float a, float b, float c) { return __builtin_fmaf(a, b, c); }
RLE_INLINE f16 fma(f16 a, f16 b, f16 c) {
  return each<f16>(
      [](fpart x, fpart y, fpart z) RLE_LAMBDA {
        fpart r;
        for (int l = 0; l < part_lanes; ++l) r[l] = __builtin_fmaf(x[l], y[l], z[l]);
        return r;
      },
      a, b, c);
}
#else
RLE_INLINE float fma(float a, float b, float c) { return __builtin_fmaf(a, b, c); }
RLE_INLINE f16 fma(f16 a, f16 b, f16 c) {
#if RLE_SIMD_LEVEL == 4
  return each<f16>([](fpart x, fpart y, fpart z)
                       RLE_LAMBDA { return fpart(_mm512_fmadd_ps(__m512(x), __m512(y), __m512(z))); },
                   a, b, c);
#else
  return each<f16>([](fpart x, fpart y, fpart z)
                       RLE_LAMBDA { return fpart(_mm256_fmadd_ps(__m256(x), __m256(y), __m256(z))); },
                   a, b, c);
#endif
}
#endif

// The 8 lanes l + 8 of x added to lanes l: the first fold of every 16-lane reduction.
RLE_INLINE std::array<float, 8> fold8(f16 x) {
  std::array<float, 8> out;
#if RLE_SIMD_LEVEL == 4
  const fpart v = x.part[0];
  using f8 = float __attribute__((vector_size(32)));
  const f8 folded = __builtin_shufflevector(v, v, 0, 1, 2, 3, 4, 5, 6, 7) +
                    __builtin_shufflevector(v, v, 8, 9, 10, 11, 12, 13, 14, 15);
  std::memcpy(out.data(), &folded, sizeof folded);
#elif RLE_SIMD_LEVEL == 3
  const fpart folded = x.part[0] + x.part[1];
  std::memcpy(out.data(), &folded, sizeof folded);
#else
  const fpart low = x.part[0] + x.part[2], high = x.part[1] + x.part[3];
  std::memcpy(out.data(), &low, sizeof low);
  std::memcpy(out.data() + 4, &high, sizeof high);
#endif
  return out;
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

// body(std::integral_constant<int, i>) for i = 0 .. N - 1, unrolled: arrays of vectors indexed by
// such constants stay in registers (a loop's index would send them to memory).
template <int N, class Body>
RLE_INLINE void unroll(Body body) {
  [&]<int... i>(std::integer_sequence<int, i...>) RLE_LAMBDA { (body(std::integral_constant<int, i>{}), ...); }
  (std::make_integer_sequence<int, N>{});
}

// body(F, j) for j in [0, n), 16 at a time (F = f16) and then one at a time (F = float).
template <class Body>
RLE_INLINE void for_wide(std::int64_t n, Body body) {
  std::int64_t j = 0;
  for (; j + 16 <= n; j += 16) body(f16{}, j);
  for (; j < n; ++j) body(0.0f, j);
}

#if RLE_SIMD_LEVEL >= 3
using f8 = float __attribute__((vector_size(32)));

// fold8 as one 8-lane vector.
RLE_INLINE f8 fold8_vector(f16 x) {
#if RLE_SIMD_LEVEL == 4
  const fpart v = x.part[0];
  return __builtin_shufflevector(v, v, 0, 1, 2, 3, 4, 5, 6, 7) +
         __builtin_shufflevector(v, v, 8, 9, 10, 11, 12, 13, 14, 15);
#else
  return x.part[0] + x.part[1];
#endif
}

// The 8 x 8 transpose of rows r[0..7]: out[l][k] = r[k][l].
RLE_INLINE std::array<f8, 8> transpose8(const std::array<f8, 8>& r) {
  std::array<f8, 8> a, b, out;
  for (int i = 0; i < 8; i += 2) {
    a[i] = __builtin_shufflevector(r[i], r[i + 1], 0, 8, 1, 9, 4, 12, 5, 13);
    a[i + 1] = __builtin_shufflevector(r[i], r[i + 1], 2, 10, 3, 11, 6, 14, 7, 15);
  }
  for (int i = 0; i < 8; i += 4)
    for (int h = 0; h < 2; ++h) {
      b[i + 2 * h] = __builtin_shufflevector(a[i + h], a[i + h + 2], 0, 1, 8, 9, 4, 5, 12, 13);
      b[i + 2 * h + 1] = __builtin_shufflevector(a[i + h], a[i + h + 2], 2, 3, 10, 11, 6, 7, 14, 15);
    }
  for (int i = 0; i < 4; ++i) {
    out[i] = __builtin_shufflevector(b[i], b[i + 4], 0, 1, 2, 3, 8, 9, 10, 11);
    out[i + 4] = __builtin_shufflevector(b[i], b[i + 4], 4, 5, 6, 7, 12, 13, 14, 15);
  }
  return out;
}

// sums8_wide's last steps for 8 sums at once, each lane one sum (lane k of A_l is acc[k][l]): the
// folds, the tail's terms into lanes l of the 8 partial sums and the pairwise sum, as vector adds.
template <class Term>
RLE_INLINE std::array<float, 8> transposed_finish(const std::array<f16, 8>& even, const std::array<f16, 8>& odd,
                                                  std::int64_t j, std::int64_t n, Term term) {
  std::array<f8, 8> rows;
  for (int k = 0; k < 8; ++k) rows[k] = fold8_vector(even[k] + odd[k]);
  std::array<f8, 8> acc = transpose8(rows);
  auto add = [&](int l, std::int64_t at) RLE_LAMBDA {
    const std::array<float, 8> t = term(0.0f, at);
    f8 v;
    std::memcpy(&v, t.data(), sizeof v);
    acc[l] += v;
  };
  for (; j + 8 <= n; j += 8)
    for (int l = 0; l < 8; ++l) add(l, j + l);
  for (; j < n; ++j) add(0, j);
  const f8 sum = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
  std::array<float, 8> out;
  std::memcpy(out.data(), &sum, sizeof sum);
  return out;
}
#endif

// sum_j term(F, j) for j in [0, n), the terms generic over F (a float j, or f16 with the terms
// j .. j + 15), in a fixed order: vectors of 16 terms into two 16-lane partial sums, alternately
// (two dependency chains, so that the adds overlap), those added and folded to 8 lanes (fold8),
// the rest one at a time into those 8 as sum8, and the 8 added pairwise. sums8_wide takes K such
// sums in one pass (term returns std::array<F, K>).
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
  if constexpr (K == 8 && level >= 3) {  // the same sums, eight at a time across the lanes
    return transposed_finish(even, odd, j, n, term);
  } else {
    std::array<std::array<float, 8>, K> acc;
    for (std::size_t k = 0; k < K; ++k) acc[k] = fold8(even[k] + odd[k]);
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
      const auto& a = acc[k];
      out[k] = ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]));
    }
    return out;
  }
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

// out[j] = 0 + x[j] for j in [0, n): x with -0 as +0, so that broadcast() of out[j] is F{} + x[j].
RLE_INLINE void plus_zero(const float* x, std::int64_t n, float* out) {
  for_wide(n, [&](auto f, std::int64_t j) RLE_LAMBDA {
    using F = decltype(f);
    store(out + j, F{} + load<F>(x + j));
  });
}

// What column_sum reads of each of `rows` rows of K values: the first as it is (a product), the
// others plus zero (broadcast as F{} + x); column_sums reads such a copy.
RLE_INLINE void column_sum_operands(const float* x, std::int64_t rows, std::int64_t K, float* out) {
  for (std::int64_t r = 0; r < rows; ++r) {
    out[r * K] = x[r * K];
    plus_zero(x + r * K + 1, K - 1, out + r * K + 1);
  }
}

// column_sum of R vectors x_r = x + r x_stride over the same matrix, read from column_sum_operands'
// copy (broadcast from memory): each load of the matrix serves R sums (register blocking), and
// each sum is column_sum's, in its order.
template <class F, int R>
RLE_INLINE std::array<F, R> column_sums(const float* x, std::int64_t x_stride, const float* m, std::int64_t K,
                                        std::int64_t stride) {
  std::array<F, R> s;
  const F m0 = load<F>(m);
  unroll<R>([&](auto r) RLE_LAMBDA { s[r] = x[r * x_stride] * m0; });
  for (std::int64_t k = 1; k < K; ++k) {
    const F mk = load<F>(m + k * stride);
    unroll<R>([&](auto r) RLE_LAMBDA { s[r] = fma(broadcast<F>(x + r * x_stride + k), mk, s[r]); });
  }
  return s;
}

// The R x C dot products <a_r, b_c> of a_r = a + r a_stride and b_c = b + c b_stride over n
// elements at once, each in dot's order: out[r * C + c]. Each vector loaded serves several sums.
template <int R, int C>
RLE_INLINE std::array<float, R * C> dots(const float* a, std::int64_t a_stride, const float* b, std::int64_t b_stride,
                                         std::int64_t n) {
  return sums8_wide<R * C>(n, [&](auto f, std::int64_t j) RLE_LAMBDA {
    using F = decltype(f);
    std::array<F, R> ar;
    unroll<R>([&](auto r) RLE_LAMBDA { ar[r] = load<F>(a + r * a_stride + j); });
    std::array<F, R * C> t;
    unroll<C>([&](auto c) RLE_LAMBDA {
      const F bc = load<F>(b + c * b_stride + j);
      unroll<R>([&](auto r) RLE_LAMBDA { t[r * C + c] = ar[r] * bc; });
    });
    return t;
  });
}

}  // namespace rle::simd::RLE_SIMD_NS

#endif  // RLE_SIMD_DEFINE
