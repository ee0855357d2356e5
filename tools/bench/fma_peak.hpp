// The fused multiply-add peak of one CPU level: independent chains of rle::simd's fma() on 16-float
// vectors, as many as keep the level's FMA units busy; compiled once per level by
// rle/kernels/each_level.hpp (so no includes here). The baseline's is its exact emulation's.
namespace bench::RLE_SIMD_NS {

using namespace rle::simd::RLE_SIMD_NS;

// Floating-point operations (2 per lane and FMA) per second over `rounds` rounds of every chain.
inline double fma_peak(std::int64_t rounds) {
  constexpr int chains =
      level == 1 ? 4 : 12;  // 12 vectors: 24 AVX2 registers, more than 16, but 4 FMA pipes (Zen 5) need them
  static constexpr float scale = 1.0000001f, step = 1e-7f;
  std::array<f16, chains> acc;
  unroll<chains>([&](auto i) RLE_LAMBDA {
    const float start = static_cast<float>(i);
    acc[i] = broadcast<f16>(&start);
  });
  const f16 m = broadcast<f16>(&scale), c = broadcast<f16>(&step);
  const auto start = std::chrono::steady_clock::now();
  for (std::int64_t r = 0; r < rounds; ++r) unroll<chains>([&](auto i) RLE_LAMBDA { acc[i] = fma(acc[i], m, c); });
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  f16 all{};  // every chain's result used, so that none is left out
  unroll<chains>([&](auto i) RLE_LAMBDA { all += acc[i]; });
  float sink[16];
  store(sink, all);
  volatile float keep = sink[0];
  (void)keep;
  return static_cast<double>(rounds) * chains * 16 * 2 / seconds;
}

}  // namespace bench::RLE_SIMD_NS
