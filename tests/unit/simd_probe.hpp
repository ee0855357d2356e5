// A kernel of rle/kernels/simd.hpp's fma alone, compiled per CPU level for test_kernels.cpp.
namespace simd_probe::RLE_SIMD_NS {

using namespace rle::simd::RLE_SIMD_NS;

// out[j] = fma(a[j], b[j], c[j]): 16 at a time, the rest one at a time.
inline void fma_each(const float* a, const float* b, const float* c, float* out, std::int64_t n) {
  for_wide(n, [&](auto f, std::int64_t j) RLE_LAMBDA {
    using F = decltype(f);
    store(out + j, fma(load<F>(a + j), load<F>(b + j), load<F>(c + j)));
  });
}

}  // namespace simd_probe::RLE_SIMD_NS
