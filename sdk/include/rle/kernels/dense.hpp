// The dense layers' kernels of rle/kernels/inference.hpp, compiled once per CPU level by
// rle/kernels/each_level.hpp (so no includes here): the fast paths' layers in double, and the
// products of ReLU stacks. Each sum has one fixed order: every level gives the same numbers.
namespace rle::inference::RLE_SIMD_NS {

using namespace rle::simd::RLE_SIMD_NS;

// y = W x + b for `count` rows of W [.., in] at w (and of b), in double: eight interleaved chains,
// so that the multiply-adds overlap and the loop vectorizes, added pairwise.
inline void linear(const float* w, const float* b, std::int64_t in, const double* x, double* y, std::int64_t count) {
  for (std::int64_t r = 0; r < count; ++r) {
    const float* row = w + r * in;
    double s[8] = {};
    std::int64_t i = 0;
    for (; i + 8 <= in; i += 8)
      for (int k = 0; k < 8; ++k) s[k] += static_cast<double>(row[i + k]) * x[i + k];
    for (; i < in; ++i) s[0] += static_cast<double>(row[i]) * x[i];
    y[r] = b[r] + (((s[0] + s[1]) + (s[2] + s[3])) + ((s[4] + s[5]) + (s[6] + s[7])));
  }
}

// The products of a ReLU stack (inference.hpp's ReluStack): C = A B with A [P, R] read as
// A(p, r) = a[p ap + r ar] (so W and W^T alike, without a copy) and broadcast, B [R, Q] and C [P, Q]
// row-major. Each C[p][q] is a chain of fused multiply-adds over r = 0 .. R - 1 in order, from 0,
// then bias[p] added when there is a bias: one order, so every level gives the same numbers, and a
// column's numbers (a sample's, in a stack's column layout) do not depend on the other columns.
// Register tiles of kTileRows rows x kTileVectors 16-float vectors accumulate over the whole of r.
inline constexpr int kTileRows = level == 4   ? 12
                                 : level == 3 ? 6
                                              : 2,
                     kTileVectors = level == 4 ? 2 : 1, kEdgeRows = level == 4 ? 4 : 2;

struct Operands {
  const float* a;
  std::int64_t ap, ar;
  const float* b;
  std::int64_t ldb;
  float* c;
  std::int64_t ldc, R;
  const float* bias;
};

// Rows p .. p + PR - 1 of C, columns q .. q + V * 16 - 1 (F = f16) or column q alone (float, V = 1).
template <class F, int PR, int V>
RLE_INLINE void gemm_tile(const Operands& o, std::int64_t p, std::int64_t q) {
  std::array<F, PR * V> acc{};
  for (std::int64_t r = 0; r < o.R; ++r) {
    std::array<F, V> bv;
    unroll<V>([&](auto v) RLE_LAMBDA { bv[v] = load<F>(o.b + r * o.ldb + q + 16 * v); });
    unroll<PR>([&](auto i) RLE_LAMBDA {
      const F av = broadcast<F>(o.a + (p + i) * o.ap + r * o.ar);
      unroll<V>([&](auto v) RLE_LAMBDA { acc[i * V + v] = fma(av, bv[v], acc[i * V + v]); });
    });
  }
  unroll<PR>([&](auto i) RLE_LAMBDA {
    unroll<V>([&](auto v) RLE_LAMBDA {
      const F sum = o.bias ? acc[i * V + v] + o.bias[p + i] : acc[i * V + v];
      store(o.c + (p + i) * o.ldc + q + 16 * v, sum);
    });
  });
}

// Every row of the columns [q, q + width): tiles of kTileRows rows, then kEdgeRows, then one.
template <class F, int V>
RLE_INLINE void gemm_columns(const Operands& o, std::int64_t P, std::int64_t q) {
  std::int64_t p = 0;
  for (; p + kTileRows <= P; p += kTileRows) gemm_tile<F, kTileRows, V>(o, p, q);
  for (; p + kEdgeRows <= P; p += kEdgeRows) gemm_tile<F, kEdgeRows, V>(o, p, q);
  for (; p < P; ++p) gemm_tile<F, 1, V>(o, p, q);
}

inline void gemm(const float* a, std::int64_t ap, std::int64_t ar, const float* b, std::int64_t ldb, float* c,
                 std::int64_t ldc, std::int64_t P, std::int64_t Q, std::int64_t R, const float* bias) {
  const Operands o{a, ap, ar, b, ldb, c, ldc, R, bias};
  std::int64_t q = 0;
  for (; q + 16 * kTileVectors <= Q; q += 16 * kTileVectors) gemm_columns<f16, kTileVectors>(o, P, q);
  for (; q + 16 <= Q; q += 16) gemm_columns<f16, 1>(o, P, q);
  for (; q < Q; ++q) gemm_columns<float, 1>(o, P, q);
}

// out[r] = sum_q x[r][q] for the rows of x [P, Q] (row-major), in sums8_wide's order: a bias's
// gradient from the stack's column layout.
inline void row_sums(const float* x, std::int64_t P, std::int64_t Q, float* out) {
  for (std::int64_t p = 0; p < P; ++p)
    out[p] = sum8_wide(Q, [&](auto f, std::int64_t j) RLE_LAMBDA { return load<decltype(f)>(x + p * Q + j); });
}

// out [cols, rows] = x [rows, cols]^T: 16 x 8 blocks in registers (two 8 x 8 transposes, so that
// each row written is a whole cache line) where the level has 8-float vectors, the edges one at a
// time.
inline void transpose(const float* x, std::int64_t rows, std::int64_t cols, float* out) {
  std::int64_t r0 = 0, c0 = 0;
#if RLE_SIMD_LEVEL >= 3
  for (; r0 + 16 <= rows; r0 += 16)
    for (c0 = 0; c0 + 8 <= cols; c0 += 8) {
      std::array<f8, 8> top, bottom;
      for (int i = 0; i < 8; ++i) {
        std::memcpy(&top[i], x + (r0 + i) * cols + c0, sizeof(f8));
        std::memcpy(&bottom[i], x + (r0 + 8 + i) * cols + c0, sizeof(f8));
      }
      const auto t = transpose8(top), b = transpose8(bottom);
      for (int i = 0; i < 8; ++i) {
        std::memcpy(out + (c0 + i) * rows + r0, &t[i], sizeof(f8));
        std::memcpy(out + (c0 + i) * rows + r0 + 8, &b[i], sizeof(f8));
      }
    }
#endif
  // What the blocks left: the columns from c0 of the blocked rows, then the rows from r0.
  for (std::int64_t r = 0; r < r0; ++r)
    for (std::int64_t c = c0; c < cols; ++c) out[c * rows + r] = x[r * cols + c];
  for (std::int64_t r = r0; r < rows; ++r)
    for (std::int64_t c = 0; c < cols; ++c) out[c * rows + r] = x[r * cols + c];
}

// x = max(x, 0) for n floats (NaN stays NaN, as torch::relu).
inline void relu(float* x, std::int64_t n) {
  for_wide(n, [&](auto f, std::int64_t j) RLE_LAMBDA {
    using F = decltype(f);
    const F v = load<F>(x + j);
    store(x + j, select(v < 0.0f, F{}, v));
  });
}

// d = 0 where the ReLU's output y is 0 (at most 0), for n floats: ReLU's backward pass.
inline void relu_backward(const float* y, float* d, std::int64_t n) {
  for_wide(n, [&](auto f, std::int64_t j) RLE_LAMBDA {
    using F = decltype(f);
    store(d + j, select(load<F>(y + j) > 0.0f, load<F>(d + j), F{}));
  });
}

inline constexpr DenseKernels kernels{&linear, &gemm, &row_sums, &transpose, &relu, &relu_backward};

}  // namespace rle::inference::RLE_SIMD_NS
