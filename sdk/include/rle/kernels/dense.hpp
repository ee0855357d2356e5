// The dense layers' kernels of rle/kernels/inference.hpp, compiled once per CPU level by
// rle/kernels/each_level.hpp (so no includes here). Each sum has one fixed order: every level
// gives the same numbers.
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

// y_in = b_n + <x_i, W_n> for x [S, K], W [N, K], y [S, N].
inline void narrow_forward(const float* x, const float* w, const float* b, std::int64_t S, std::int64_t K,
                           std::int64_t N, float* y) {
  for (std::int64_t i = 0; i < S; ++i)
    for (std::int64_t n = 0; n < N; ++n) y[i * N + n] = b[n] + dot(x + i * K, w + n * K, K);
}

// dW_n += sum_i dy_in x_i (in order of the rows) into dw [N, K] (zeros), and, when dx is not null,
// dx_i = sum_n dy_in W_n (fused multiply-adds in order of n) into dx [S, K].
inline void narrow_backward(const float* dy, const float* x, const float* w, std::int64_t S, std::int64_t K,
                            std::int64_t N, float* dw, float* dx) {
  for (std::int64_t i = 0; i < S; ++i) {
    const float *xi = x + i * K, *dyi = dy + i * N;
    for_wide(K, [&](auto f, std::int64_t k) RLE_LAMBDA {
      using F = decltype(f);
      const F xk = load<F>(xi + k);
      for (std::int64_t n = 0; n < N; ++n) {
        float* acc = dw + n * K + k;
        store(acc, fma(F{} + dyi[n], xk, load<F>(acc)));
      }
      if (dx) store(dx + i * K + k, column_sum<F>(dyi, w + k, N, K));
    });
  }
}

inline constexpr DenseKernels kernels{&linear, &narrow_forward, &narrow_backward};

}  // namespace rle::inference::RLE_SIMD_NS
