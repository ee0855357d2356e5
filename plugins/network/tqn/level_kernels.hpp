// The TQN's kernels, compiled once per CPU level by rle/kernels/each_level.hpp (so no includes
// here; kernels.hpp declares what they share), each the math of one block of a transformer layer
// with its backward pass: the dropout masks' expansion, the attention over the minibatch, add &
// norm, the feed-forward block and the attention's small linear maps. They are written on
// rle::simd's 16-float vectors, generic over F = float (one element) or f16 (16 consecutive ones),
// and give the same numbers on every level.
namespace tqn::RLE_SIMD_NS {

using namespace rle::simd::RLE_SIMD_NS;

// The element indices first, first + 1, ... as 32-bit integers.
template <class F>
RLE_INLINE auto indices(std::int64_t first) {
  const auto e = static_cast<std::uint32_t>(first);
  if constexpr (std::is_same_v<F, float>) return e;
  else return iota(e);
}

// Element e of a mask is kept when hash(e) < keep: Wellons' lowbias32 of e keyed by the seed's
// halves (xor, times an odd number), a bijection of e per seed. 32-bit arithmetic, so the loops
// over elements vectorize (masks have fewer than 2^32 elements).
template <class U>
RLE_INLINE U mix(U x) {
  x = x ^ (x >> 16);
  x = x * 0x7feb352dU;
  x = x ^ (x >> 15);
  x = x * 0x846ca68bU;
  return x ^ (x >> 16);
}
// Whether element e (or e, e + 1, ...) is kept: a bool, or a lane mask.
template <class F>
RLE_INLINE auto keeps(const DropoutMask& mask, std::int64_t e) {
  return mix((indices<F>(e) ^ mask.lo) * mask.hi) < mask.keep;
}
// x where element e (or e, e + 1, ...) is kept, else 0.
template <class F>
RLE_INLINE F masked(const DropoutMask& mask, F x, std::int64_t e) {
  return select(keeps<F>(mask, e), x, F{});
}
// x times the mask's value of element e (or of e, e + 1, ...): scale or 0. x * scale is taken
// whether kept or not, so that loops load x unmasked.
template <class F>
RLE_INLINE F value(const DropoutMask& mask, F x, std::int64_t e) {
  return masked(mask, x * mask.scale, e);
}
// out[j] = value(x[j], first + j) for j in [0, n).
RLE_INLINE void apply(const DropoutMask& mask, const float* x, float* out, std::int64_t first, std::int64_t n) {
  for_wide(
      n, [&](auto f, std::int64_t j) RLE_LAMBDA { store(out + j, value(mask, load<decltype(f)>(x + j), first + j)); });
}
// out[j] = the mask's value (scale or 0) of element first + j, for j in [0, n).
inline void mask_values(DropoutMask mask, std::int64_t first, std::int64_t n, float* out) {
  for_wide(n, [&](auto f, std::int64_t j) RLE_LAMBDA { store(out + j, value(mask, decltype(f){} + 1.0f, first + j)); });
}

// exp(x) for x <= 0 (Cephes' expf: range reduction by ln 2 and a degree-6 polynomial, about 1 ulp,
// evaluated with fused multiply-adds), branch-free so that the loops that call it vectorize; 0
// below -87.
template <class F>
RLE_INLINE F exp_nonpositive(F x) {
  const F c = select(x < -87.0f, F{} - 87.0f, x);
  const F n = (c * 1.44269504088896341f + 12582912.0f) - 12582912.0f;  // round to nearest
  const F r = fma(n, F{} + 2.12194440e-4f, fma(n, F{} - 0.693359375f, c));
  F y = fma(F{} + 1.9875691500e-4f, r, F{} + 1.3981999507e-3f);
  y = fma(y, r, F{} + 8.3334519073e-3f);
  y = fma(y, r, F{} + 4.1665795894e-2f);
  y = fma(y, r, F{} + 1.6666665459e-1f);
  y = fma(y, r, F{} + 5.0000001201e-1f);
  y = fma(y * r, r, r + 1.0f);
  return select(x > -87.0f, y * pow2(n), F{});
}

RLE_INLINE float head_max(float q, float k_low, float k_high) { return q >= 0 ? q * k_high : q * k_low; }

RLE_INLINE float max8(const float* a, std::int64_t n) {
  float top[8];
  std::fill(top, top + 8, a[0]);
  std::int64_t j = 0;
  for (; j + 8 <= n; j += 8)
    for (int l = 0; l < 8; ++l) top[l] = top[l] > a[j + l] ? top[l] : a[j + l];
  for (; j < n; ++j) top[0] = top[0] > a[j] ? top[0] : a[j];
  return *std::max_element(top, top + 8);
}

// A signed numerator of the tape (or the forward pass's row buffer) where kept, else 0.
template <class F>
RLE_INLINE F kept_part(F e) {
  return select(e > 0.0f, e, F{});
}

// The sizes, and the rows of q, k and v in column layout: row c holds dimension c of every query
// or key.
struct Shape {
  Shape(const torch::Tensor& qt, const torch::Tensor& kt, const torch::Tensor& vt, std::int64_t heads)
      : S(qt.size(1)),
        L(kt.size(1)),
        E(qt.size(0)),
        H(heads),
        D(E / H),
        root(static_cast<float>(std::sqrt(static_cast<double>(D)))),
        q_(qt),
        k_(kt),
        v_(vt) {}
  float* q(std::int64_t c) const { return q_.row(c); }
  float* k(std::int64_t c) const { return k_.row(c); }
  float* v(std::int64_t c) const { return v_.row(c); }
  std::int64_t S, L, E, H, D;
  float root;

 private:
  struct Rows {
    explicit Rows(const torch::Tensor& t) : first(t.data_ptr<float>()), stride(t.stride(0)) {}
    float* row(std::int64_t c) const { return first + c * stride; }
    float* first;
    std::int64_t stride;
  };
  Rows q_, k_, v_;
};

// Scaled dot-product attention of S queries over L keys in each of H heads, with inverted dropout
// on the attention weights (kernels.hpp says what it computes and keeps). Returns the attended
// values [S, E]; with a tape (there is a backward pass: not for the target network), keeps the
// signed e [H, S, L] and the rows' 1 / sum [H, S].
inline torch::Tensor attend(const torch::Tensor& qt, const torch::Tensor& kt, const torch::Tensor& vt,
                            std::int64_t heads, DropoutMask mask, AttendTape* tape) {
  const Shape n(qt, kt, vt, heads);
  const bool keep = tape != nullptr;
  const auto options = qt.options().requires_grad(false);
  // Without a tape, a row's e only where there is more than one dimension per head.
  auto numerators = keep ? torch::empty({heads, n.S, n.L}, options) : torch::empty({n.D == 1 ? 0 : n.L}, options);
  auto inverses = torch::empty({keep ? heads * n.S : 0}, options);
  auto out = torch::empty({n.S, n.E}, options);
  float *o = out.data_ptr<float>(), *e0 = numerators.data_ptr<float>(), *inv0 = inverses.data_ptr<float>();
  // With one dimension per head the scores of row i are q_i k_j, whose largest is q_i times the
  // largest or the smallest k_j (rounding is monotonic): exactly the scanned maximum.
  std::vector<float> k_range(2 * static_cast<std::size_t>(heads));
  if (n.D == 1)
    for (std::int64_t h = 0; h < heads; ++h) {
      const auto [low, high] = std::minmax_element(n.k(h), n.k(h) + n.L);
      k_range[2 * h] = *low;
      k_range[2 * h + 1] = *high;
    }
  // The rows, compiled with dropout and without, storing e and not: GCC kept the test of dropout
  // in the hot loops, reloaded and tested per vector (perf annotate).
  auto rows = [&](auto dropout, auto storing) RLE_LAMBDA {
    constexpr bool drop = decltype(dropout)::value, store_e = decltype(storing)::value;
    for (std::int64_t h = 0; h < heads; ++h)
      for (std::int64_t i = 0; i < n.S; ++i) {
        const std::int64_t row = (h * n.S + i) * n.L;
        float* pe = e0 + (keep ? row : 0);
        // Scores s_ij = qc x_j, x_j = k_j with one dimension per head, else x_j = q_i . k_j, qc = 1.
        float qc = 1.0f;
        const float* scores = pe;
        float top;
        if (n.D == 1) {
          qc = n.q(h)[i] / n.root;
          scores = n.k(h);
          top = head_max(qc, k_range[2 * h], k_range[2 * h + 1]);
        } else {
          std::fill(pe, pe + n.L, 0.0f);
          for (std::int64_t c = h * n.D; c < (h + 1) * n.D; ++c) {
            const float qd = n.q(c)[i] / n.root;  // as LibTorch's q / sqrt(D)
            const float* kc = n.k(c);
            for (std::int64_t j = 0; j < n.L; ++j) pe[j] += qd * kc[j];
          }
          top = max8(pe, n.L);
        }
        // e_ij, and e_ij where kept, else 0; e stored (signed) for the tape or for the rows of v.
        auto numerator = [&](auto f, std::int64_t j) RLE_LAMBDA {
          using F = decltype(f);
          const F e = exp_nonpositive(qc * load<F>(scores + j) - top);
          if constexpr (drop) {
            const auto k = keeps<F>(mask, row + j);
            if constexpr (store_e) store(pe + j, select(k, e, -e));
            return std::array{e, select(k, e, F{})};
          } else {
            if constexpr (store_e) store(pe + j, e);
            return std::array{e, e};
          }
        };
        const float scale = drop ? mask.scale : 1.0f;
        if (n.D == 1) {  // the sum and the kept e times v in the same pass
          const float* vc = n.v(h);
          const auto [sum, weighed] = sums8_wide<2>(n.L, [&](auto f, std::int64_t j) RLE_LAMBDA {
            const auto [e, kept] = numerator(f, j);
            return std::array{e, kept * load<decltype(f)>(vc + j)};
          });
          if (keep) inv0[h * n.S + i] = 1.0f / sum;
          o[i * n.E + h] = weighed / sum * scale;
          continue;
        }
        const float sum = sum8_wide(n.L, [&](auto f, std::int64_t j) RLE_LAMBDA { return numerator(f, j)[0]; });
        if (keep) inv0[h * n.S + i] = 1.0f / sum;
        for (std::int64_t c = h * n.D; c < (h + 1) * n.D; ++c) {
          const float* vd = n.v(c);
          o[i * n.E + c] = sum8_wide(n.L,
                                     [&](auto f, std::int64_t j) RLE_LAMBDA {
                                       using F = decltype(f);
                                       return kept_part(load<F>(pe + j)) * load<F>(vd + j);
                                     }) /
                           sum * scale;
        }
      }
  };
  const bool store_e = keep || n.D > 1;
  if (mask.active() && store_e) rows(std::true_type{}, std::true_type{});
  else if (mask.active()) rows(std::true_type{}, std::false_type{});
  else if (store_e) rows(std::false_type{}, std::true_type{});
  else rows(std::false_type{}, std::false_type{});
  if (keep) *tape = {numerators, inverses, mask};
  return out;
}

// attend's backward pass (kernels.hpp has the formulas): dq, dk and dv in the column layout of q,
// k and v, into dqt [E, S] and, adding to what they hold (zeros), dkt and dvt [E, L].
inline void attend_backward(const torch::Tensor& d_out_in, const torch::Tensor& qt, const torch::Tensor& kt,
                            const torch::Tensor& vt, std::int64_t heads, const AttendTape& tape,
                            const torch::Tensor& dqt, const torch::Tensor& dkt, const torch::Tensor& dvt) {
  const Shape n(qt, kt, vt, heads), d(dqt, dkt, dvt, heads);
  const DropoutMask mask = tape.mask;  // a copy: no store of the kernel can change it
  const auto d_out = d_out_in.contiguous();
  const float *go = d_out.data_ptr<float>(), *e0 = tape.numerators.data_ptr<float>(),
              *inv0 = tape.inverses.data_ptr<float>();
  std::vector<float> d_weight(static_cast<std::size_t>(n.D == 1 ? 0 : n.L));
  auto rows = [&](auto dropout) RLE_LAMBDA {
    constexpr bool drop = decltype(dropout)::value;
    const float scale = mask.scale;
    // e where kept, else 0 (where e = 0, P = 0 and the mask does not matter).
    auto kept = [](auto e) RLE_LAMBDA { return drop ? kept_part(e) : e; };
    for (std::int64_t h = 0; h < n.H; ++h)
      for (std::int64_t i = 0; i < n.S; ++i) {
        const float* pe = e0 + (h * n.S + i) * n.L;
        const float c = inv0[h * n.S + i];
        if (n.D == 1) {  // dP_ij = M_ij g v_j with g = dO_i
          const float g = go[i * n.E + h], qc = n.q(h)[i] / n.root;
          const float *vc = n.v(h), *kc = n.k(h);
          float *gv = d.v(h), *gk = d.k(h);
          const float dot = c * scale * g * sum8_wide(n.L, [&](auto f, std::int64_t j) RLE_LAMBDA {
                              using F = decltype(f);
                              return kept(load<F>(pe + j)) * load<F>(vc + j);
                            });
          const float dv_scale = c * scale * g, dk_scale = c * qc;
          // dS_ij / c = u_j (dP_ij - dot).
          d.q(h)[i] = c *
                      sum8_wide(n.L,
                                [&](auto f, std::int64_t j) RLE_LAMBDA {
                                  using F = decltype(f);
                                  const F e = load<F>(pe + j), u = drop ? magnitude(e) : e, v = load<F>(vc + j);
                                  const F dp = drop ? select(e > 0.0f, (scale * g) * v, F{}) : g * v;
                                  const F ds = u * (dp - dot);
                                  store(gk + j, fma(ds, F{} + dk_scale, load<F>(gk + j)));
                                  store(gv + j, fma(kept(e), F{} + dv_scale, load<F>(gv + j)));
                                  return ds * load<F>(kc + j);
                                }) /
                      n.root;
          continue;
        }
        float* dp = d_weight.data();
        for (std::int64_t cd = h * n.D; cd < (h + 1) * n.D; ++cd) {
          const float g = go[i * n.E + cd], dv_scale = c * scale * g;
          const float* vd = n.v(cd);
          float* gv = d.v(cd);
          const bool first = cd == h * n.D;
          for_wide(n.L, [&](auto f, std::int64_t j) RLE_LAMBDA {
            using F = decltype(f);
            store(dp + j, (first ? F{} : load<F>(dp + j)) + g * load<F>(vd + j));
            store(gv + j, fma(kept(load<F>(pe + j)), F{} + dv_scale, load<F>(gv + j)));
          });
        }
        const float dot = c * sum8_wide(n.L, [&](auto f, std::int64_t j) RLE_LAMBDA {
                            using F = decltype(f);
                            const F e = load<F>(pe + j);
                            F g = load<F>(dp + j);
                            if constexpr (drop) store(dp + j, g = select(e > 0.0f, g * scale, F{}));
                            return (drop ? magnitude(e) : e) * g;
                          });
        for (std::int64_t j = 0; j < n.L; ++j) dp[j] = std::fabs(pe[j]) * (dp[j] - dot);
        for (std::int64_t cd = h * n.D; cd < (h + 1) * n.D; ++cd) {
          const float qc = n.q(cd)[i] / n.root;
          float* gk = d.k(cd);
          for (std::int64_t j = 0; j < n.L; ++j) gk[j] += dp[j] * (c * qc);
          d.q(cd)[i] = c * dot8(dp, n.k(cd), n.L) / n.root;
        }
      }
  };
  if (mask.active()) rows(std::true_type{});
  else rows(std::false_type{});
}

// The indices first, first + stride, ..., first + 15 stride (F = f16), or first (float).
template <class F>
RLE_INLINE auto strided_indices(std::int64_t first, std::int64_t stride) {
  const auto e = static_cast<std::uint32_t>(first);
  if constexpr (std::is_same_v<F, float>) return e;
  else return iota(0) * static_cast<std::uint32_t>(stride) + e;
}
// Whether element e (or e, e + stride, ...) of a mask is kept.
template <class F>
RLE_INLINE auto keeps_strided(const DropoutMask& mask, std::int64_t e, std::int64_t stride) {
  return mix((strided_indices<F>(e, stride) ^ mask.lo) * mask.hi) < mask.keep;
}
// x into p, p + stride, ... (one lane each), or into p.
RLE_INLINE void scatter(float* p, std::int64_t, float x) { *p = x; }
RLE_INLINE void scatter(float* p, std::int64_t stride, f16 x) {
  float lanes[16];
  store(lanes, x);
  for (int l = 0; l < 16; ++l) p[l * stride] = lanes[l];
}

// N sequences of T tokens in lane layout: element (c, t, n) at (c T + t) N + n, so that a vector
// holds one dimension of one position of 16 consecutive sequences.
struct Lanes {
  std::int64_t N, T;
  std::vector<float> values;
  Lanes(std::int64_t n, std::int64_t t, std::int64_t E) : N(n), T(t), values(static_cast<std::size_t>(E * t * n)) {}
  float* at(std::int64_t c, std::int64_t t) { return values.data() + (c * T + t) * N; }
  const float* at(std::int64_t c, std::int64_t t) const { return values.data() + (c * T + t) * N; }
  // From column layout [E, N T] (column n T + t), rows of the matrix `stride` apart.
  static Lanes from_columns(const float* p, std::int64_t stride, std::int64_t E, std::int64_t N, std::int64_t T) {
    Lanes l(N, T, E);
    for (std::int64_t c = 0; c < E; ++c)
      for (std::int64_t n = 0; n < N; ++n)
        for (std::int64_t t = 0; t < T; ++t) l.at(c, t)[n] = p[c * stride + n * T + t];
    return l;
  }
  static Lanes from_columns(const torch::Tensor& t, std::int64_t N) {
    return from_columns(t.data_ptr<float>(), t.stride(0), t.size(0), N, t.size(1) / N);
  }
  // Added into column layout.
  void add_to_columns(float* p, std::int64_t stride, std::int64_t E) const {
    for (std::int64_t c = 0; c < E; ++c)
      for (std::int64_t n = 0; n < N; ++n)
        for (std::int64_t t = 0; t < T; ++t) p[c * stride + n * T + t] += at(c, t)[n];
  }
};

// Attention in each of N sequences (attend_over = "sample": one token each; "features": a sample's
// features as tokens): sequence n's S queries over its L keys in H heads, with inverted dropout on
// the weights, what attend computes per sequence, vectorized across sequences: each of 16 lanes
// holds one sequence and computes it in the scalar order (sums over the keys and a head's
// dimensions in order), so that every level gives the same numbers and a sequence's numbers do
// not depend on the others. q [E, N S], k and v [E, N L] in column layout (column n S + i: query i
// of sequence n); the mask's element (n, h, i, j) is ((n H + h) S + i) L + j, the op-by-op form's
// [N H, S, L] weights. Returns the attended values [N S, E]; with a tape keeps the signed e
// [H, S, L, N] and 1 / sum [H, S, N] in lane layout.
inline torch::Tensor attend_sequences(const torch::Tensor& qt, const torch::Tensor& kt, const torch::Tensor& vt,
                                      std::int64_t heads, std::int64_t N, DropoutMask mask, AttendTape* tape) {
  const std::int64_t E = qt.size(0), S = qt.size(1) / N, L = kt.size(1) / N, H = heads, D = E / H;
  const float root = static_cast<float>(std::sqrt(static_cast<double>(D)));
  const Lanes q = Lanes::from_columns(qt, N), k = Lanes::from_columns(kt, N), v = Lanes::from_columns(vt, N);
  const auto options = qt.options().requires_grad(false);
  auto out = torch::empty({N * S, E}, options);
  auto numerators = torch::empty({tape ? H * S * L * N : 0}, options),
       inverses = torch::empty({tape ? H * S * N : 0}, options);
  float *o = out.data_ptr<float>(), *e0 = numerators.data_ptr<float>(), *inv0 = inverses.data_ptr<float>();
  // Per vector of sequences: q_i / sqrt(D) of the head's dimensions, the scores and the kept e.
  std::vector<float> scaled(static_cast<std::size_t>(16 * D)), scores(static_cast<std::size_t>(16 * L)),
      kept(static_cast<std::size_t>(16 * L));
  const bool drop = mask.active();
  const float scale = drop ? mask.scale : 1.0f;
  for (std::int64_t h = 0; h < H; ++h)
    for (std::int64_t i = 0; i < S; ++i)
      for_wide(N, [&](auto f, std::int64_t n) RLE_LAMBDA {
        using F = decltype(f);
        for (std::int64_t c = 0; c < D; ++c) store(scaled.data() + 16 * c, load<F>(q.at(h * D + c, i) + n) / root);
        F top{};
        for (std::int64_t j = 0; j < L; ++j) {
          F s{};
          for (std::int64_t c = 0; c < D; ++c) s += load<F>(scaled.data() + 16 * c) * load<F>(k.at(h * D + c, j) + n);
          store(scores.data() + 16 * j, s);
          top = j == 0 ? s : select(s > top, s, top);
        }
        F sum{};
        for (std::int64_t j = 0; j < L; ++j) {
          const F e = exp_nonpositive(load<F>(scores.data() + 16 * j) - top);
          sum += e;
          F stored = e, weight = e;
          if (drop) {
            const auto keep = keeps_strided<F>(mask, ((n * H + h) * S + i) * L + j, H * S * L);
            stored = select(keep, e, -e);
            weight = select(keep, e, F{});
          }
          store(kept.data() + 16 * j, weight);
          if (tape) store(e0 + ((h * S + i) * L + j) * N + n, stored);
        }
        if (tape) store(inv0 + (h * S + i) * N + n, 1.0f / sum);
        for (std::int64_t c = h * D; c < (h + 1) * D; ++c) {
          F acc{};
          for (std::int64_t j = 0; j < L; ++j) acc += load<F>(kept.data() + 16 * j) * load<F>(v.at(c, j) + n);
          scatter(o + (n * S + i) * E + c, S * E, acc / sum * scale);
        }
      });
  if (tape) *tape = {numerators, inverses, mask};
  return out;
}

// attend_sequences' backward pass (attend's formulas, per sequence): dq into dqt [E, N S] and, adding
// to what they hold, dk and dv into dkt and dvt [E, N L], all in column layout.
inline void attend_sequences_backward(const torch::Tensor& d_out_in, const torch::Tensor& qt, const torch::Tensor& kt,
                                      const torch::Tensor& vt, std::int64_t heads, std::int64_t N,
                                      const AttendTape& tape, const torch::Tensor& dqt, const torch::Tensor& dkt,
                                      const torch::Tensor& dvt) {
  const std::int64_t E = qt.size(0), S = qt.size(1) / N, L = kt.size(1) / N, H = heads, D = E / H;
  const float root = static_cast<float>(std::sqrt(static_cast<double>(D)));
  const DropoutMask mask = tape.mask;
  const bool drop = mask.active();
  const float scale = drop ? mask.scale : 1.0f;
  const Lanes q = Lanes::from_columns(qt, N), k = Lanes::from_columns(kt, N), v = Lanes::from_columns(vt, N);
  const auto d_out = d_out_in.contiguous();
  // dO in lane layout: the rows [N S, E] are column layout [E, N S] with rows 1 apart and columns E.
  Lanes g(N, S, E), dq(N, S, E), dk(N, L, E), dv(N, L, E);
  const float* go = d_out.data_ptr<float>();
  for (std::int64_t c = 0; c < E; ++c)
    for (std::int64_t n = 0; n < N; ++n)
      for (std::int64_t i = 0; i < S; ++i) g.at(c, i)[n] = go[(n * S + i) * E + c];
  const float *e0 = tape.numerators.data_ptr<float>(), *inv0 = tape.inverses.data_ptr<float>();
  std::vector<float> dp(static_cast<std::size_t>(16 * L)), scaled(static_cast<std::size_t>(16 * D));  // q_i / sqrt(D)
  for (std::int64_t h = 0; h < H; ++h)
    for (std::int64_t i = 0; i < S; ++i)
      for_wide(N, [&](auto f, std::int64_t n) RLE_LAMBDA {
        using F = decltype(f);
        const F inv = load<F>(inv0 + (h * S + i) * N + n);
        for (std::int64_t c = 0; c < D; ++c) store(scaled.data() + 16 * c, load<F>(q.at(h * D + c, i) + n) / root);
        // dP_j = M_j (dO_i . v_j); dv_j += M_j P_j dO_i; then dot = sum_l P_l dP_l.
        F dot{};
        for (std::int64_t j = 0; j < L; ++j) {
          const F e = load<F>(e0 + ((h * S + i) * L + j) * N + n);
          const F u = drop ? magnitude(e) : e, weight = drop ? kept_part(e) * (inv * scale) : e * inv;
          F gv{};
          for (std::int64_t c = h * D; c < (h + 1) * D; ++c) {
            const F gc = load<F>(g.at(c, i) + n);
            gv += gc * load<F>(v.at(c, j) + n);
            store(dv.at(c, j) + n, fma(weight, gc, load<F>(dv.at(c, j) + n)));
          }
          const F dpj = drop ? select(e > 0.0f, gv * scale, F{}) : gv;
          store(dp.data() + 16 * j, dpj);
          dot += (inv * u) * dpj;
        }
        // dS_j = P_j (dP_j - dot); dq_i = sum_j dS_j k_j / sqrt(D); dk_j += dS_j q_i / sqrt(D).
        for (std::int64_t j = 0; j < L; ++j) {
          const F e = load<F>(e0 + ((h * S + i) * L + j) * N + n);
          const F ds = (inv * (drop ? magnitude(e) : e)) * (load<F>(dp.data() + 16 * j) - dot);
          for (std::int64_t c = h * D; c < (h + 1) * D; ++c) {
            store(dq.at(c, i) + n, fma(ds, load<F>(k.at(c, j) + n), load<F>(dq.at(c, i) + n)));
            store(dk.at(c, j) + n, fma(ds, load<F>(scaled.data() + 16 * (c - h * D)), load<F>(dk.at(c, j) + n)));
          }
        }
        for (std::int64_t c = h * D; c < (h + 1) * D; ++c) store(dq.at(c, i) + n, load<F>(dq.at(c, i) + n) / root);
      });
  dq.add_to_columns(dqt.data_ptr<float>(), dqt.stride(0), E);
  dk.add_to_columns(dkt.data_ptr<float>(), dkt.stride(0), E);
  dv.add_to_columns(dvt.data_ptr<float>(), dvt.stride(0), E);
}

// x + dropout(r), the pre-norm layers' residual.
inline torch::Tensor add_dropout(const torch::Tensor& x_in, const torch::Tensor& r_in, DropoutMask mask) {
  const auto x = x_in.contiguous(), r = r_in.contiguous();
  auto out = torch::empty(x.sizes(), x.options().requires_grad(false));
  const float *px = x.data_ptr<float>(), *pr = r.data_ptr<float>();
  float* po = out.data_ptr<float>();
  const bool drop = mask.active();
  for_wide(x.numel(), [&](auto f, std::int64_t e) RLE_LAMBDA {
    using F = decltype(f);
    const F v = load<F>(pr + e);
    store(po + e, load<F>(px + e) + (drop ? value(mask, v, e) : v));
  });
  return out;
}

// The mask's values times dy: dropout's backward pass.
inline torch::Tensor dropout_backward(const torch::Tensor& dy_in, DropoutMask mask) {
  const auto dy = dy_in.contiguous();
  if (!mask.active()) return dy;
  auto out = torch::empty(dy.sizes(), dy.options().requires_grad(false));
  apply(mask, dy.data_ptr<float>(), out.data_ptr<float>(), 0, dy.numel());
  return out;
}

// Rows the norms take at a time: their sums (in double, each in order) are independent chains.
inline constexpr int kNormRows = 8;

// LayerNorm(x + dropout(r)) over the last dimension; with a tape, keeps the normalized rows, their
// 1 / std and the mask. Statistics in double (LibTorch: float).
inline torch::Tensor add_norm(const torch::Tensor& x_in, const torch::Tensor& r_in, const torch::Tensor& weight,
                              const torch::Tensor& bias, DropoutMask mask, double eps, NormTape* tape) {
  const bool drop = mask.active();
  const auto x = x_in.contiguous(), r = r_in.contiguous();
  const auto S = x.size(0), E = x.size(1);
  const auto options = x.options().requires_grad(false);
  auto out = torch::empty({S, E}, options), normalized = torch::empty({S, E}, options),
       rstd = torch::empty({S}, options);
  const float *px = x.data_ptr<float>(), *pr = r.data_ptr<float>(), *w = weight.data_ptr<float>(),
              *b = bias.data_ptr<float>();
  float *po = out.data_ptr<float>(), *pn = normalized.data_ptr<float>(), *ps = rstd.data_ptr<float>();
  Scratch sums(static_cast<std::size_t>(S * E));  // x + dropout(r)
  for_wide(S * E, [&](auto f, std::int64_t e) RLE_LAMBDA {
    using F = decltype(f);
    const F v = load<F>(pr + e);
    store(sums.data() + e, load<F>(px + e) + (drop ? value(mask, v, e) : v));
  });
  // Rows i .. i + n - 1, each its own sums in order, interleaved: independent chains that overlap.
  auto rows = [&](auto count, std::int64_t i) RLE_LAMBDA {
    constexpr int n = decltype(count)::value;
    const float* z = sums.data() + i * E;
    std::array<double, n> mean{}, var{}, inv;
    for (std::int64_t j = 0; j < E; ++j) unroll<n>([&](auto r) RLE_LAMBDA { mean[r] += z[r * E + j]; });
    unroll<n>([&](auto r) RLE_LAMBDA { mean[r] /= static_cast<double>(E); });
    for (std::int64_t j = 0; j < E; ++j)
      unroll<n>([&](auto r) RLE_LAMBDA { var[r] += (z[r * E + j] - mean[r]) * (z[r * E + j] - mean[r]); });
    unroll<n>([&](auto r) RLE_LAMBDA {
      inv[r] = 1.0 / std::sqrt(var[r] / static_cast<double>(E) + eps);
      ps[i + r] = static_cast<float>(inv[r]);
    });
    for (std::int64_t j = 0; j < E; ++j)
      unroll<n>([&](auto r) RLE_LAMBDA {
        const std::int64_t e = (i + r) * E + j;
        pn[e] = static_cast<float>((z[r * E + j] - mean[r]) * inv[r]);
        po[e] = pn[e] * w[j] + b[j];
      });
  };
  std::int64_t i = 0;
  for (; i + kNormRows <= S; i += kNormRows) rows(std::integral_constant<int, kNormRows>{}, i);
  for (; i < S; ++i) rows(std::integral_constant<int, 1>{}, i);
  if (tape) *tape = {normalized, rstd, mask};
  return out;
}

// With n = (z - mean) rstd and y = n w + b:  dw = sum_i dy n,  db = sum_i dy,
// dz = rstd (g - mean_j g - n mean_j(g n)) with g = dy w;  dx = dz,  dr = M dz.
inline AddNormGrads add_norm_backward(const torch::Tensor& dy_in, const torch::Tensor& weight, const NormTape& tape) {
  const auto dy = dy_in.contiguous();
  const auto S = tape.normalized.size(0), E = tape.normalized.size(1);
  const auto options = tape.normalized.options();
  auto dx = torch::empty({S, E}, options), dr = torch::empty({S, E}, options);
  auto dw = torch::zeros({E}, options), db = torch::zeros({E}, options);
  const float *pn = tape.normalized.data_ptr<float>(), *ps = tape.rstd.data_ptr<float>(), *w = weight.data_ptr<float>();
  const float* g = dy.data_ptr<float>();
  float *px = dx.data_ptr<float>(), *pr = dr.data_ptr<float>(), *pw = dw.data_ptr<float>(), *pb = db.data_ptr<float>();
  std::vector<double> sum_w(static_cast<std::size_t>(E)), sum_b(static_cast<std::size_t>(E));
  // Rows i .. i + n - 1 interleaved, as in add_norm; dw and db summed over the rows in order.
  auto rows = [&](auto count, std::int64_t i) RLE_LAMBDA {
    constexpr int n = decltype(count)::value;
    std::array<double, n> mean_g{}, mean_gn{};
    for (std::int64_t j = 0; j < E; ++j)
      unroll<n>([&](auto r) RLE_LAMBDA {
        const std::int64_t e = (i + r) * E + j;
        const double gj = static_cast<double>(g[e]) * w[j];
        mean_g[r] += gj;
        mean_gn[r] += gj * pn[e];
        sum_w[j] += static_cast<double>(g[e]) * pn[e], sum_b[j] += g[e];
      });
    unroll<n>([&](auto r) RLE_LAMBDA { mean_g[r] /= static_cast<double>(E), mean_gn[r] /= static_cast<double>(E); });
    for (std::int64_t j = 0; j < E; ++j)
      unroll<n>([&](auto r) RLE_LAMBDA {
        const std::int64_t e = (i + r) * E + j;
        px[e] = static_cast<float>(ps[i + r] * (static_cast<double>(g[e]) * w[j] - mean_g[r] - pn[e] * mean_gn[r]));
      });
  };
  std::int64_t i = 0;
  for (; i + kNormRows <= S; i += kNormRows) rows(std::integral_constant<int, kNormRows>{}, i);
  for (; i < S; ++i) rows(std::integral_constant<int, 1>{}, i);
  if (const DropoutMask mask = tape.mask; mask.active()) apply(mask, px, pr, 0, S * E);
  else std::copy(px, px + S * E, pr);
  for (std::int64_t j = 0; j < E; ++j) {
    pw[j] = static_cast<float>(sum_w[j]);
    pb[j] = static_cast<float>(sum_b[j]);
  }
  return {.dx = dx, .dr = dr, .dw = dw, .db = db};
}

// How many rows the feed-forward block takes at a time, and how many rows and columns its dot
// products do: as many sums as the level's registers hold (the blocking changes no number: each
// sum keeps its order).
inline constexpr std::int64_t kRows = 4,
                              kDotRows = level == 4   ? 4
                                         : level == 3 ? 2
                                                      : 1,
                              kDotColumns = level == 4 ? 2 : 1;
inline constexpr int kColumnSums = level == 4 ? 8 : level == 3 ? 4 : 2;

// out[r E + c] = bias[c] + <rows_r, w_c> (without a bias, the dot alone) for `count` rows at `rows`
// (F apart) and the E rows of w [E, F]: dot's sums, R x C at a time.
template <std::int64_t R, std::int64_t C>
RLE_INLINE void dot_block(const float* rows, const float* w, const float* bias, std::int64_t c, std::int64_t E,
                          std::int64_t F, float* out) {
  const auto d = dots<R, C>(rows, F, w + c * F, F, F);
  for (std::int64_t r = 0; r < R; ++r)
    for (std::int64_t k = 0; k < C; ++k) out[r * E + c + k] = bias ? bias[c + k] + d[r * C + k] : d[r * C + k];
}
inline void dot_rows(const float* rows, std::int64_t count, const float* w, const float* bias, std::int64_t E,
                     std::int64_t F, float* out) {
  auto columns = [&](auto height, std::int64_t i) RLE_LAMBDA {
    constexpr std::int64_t R = decltype(height)::value;
    std::int64_t c = 0;
    for (; c + kDotColumns <= E; c += kDotColumns)
      dot_block<R, kDotColumns>(rows + i * F, w, bias, c, E, F, out + i * E);
    for (; c < E; ++c) dot_block<R, 1>(rows + i * F, w, bias, c, E, F, out + i * E);
  };
  std::int64_t i = 0;
  for (; i + kDotRows <= count; i += kDotRows) columns(std::integral_constant<std::int64_t, kDotRows>{}, i);
  for (; i < count; ++i) columns(std::integral_constant<std::int64_t, 1>{}, i);
}

// linear2(dropout(relu(linear1(x)))), kRows rows at a time: their hidden units stay in L1 between
// the two products. With `dropped`, keeps relu's output after dropout there.
inline torch::Tensor feed_forward(const torch::Tensor& x_in, const FeedForwardParams& w, DropoutMask mask,
                                  torch::Tensor* dropped) {
  const bool drop = mask.active();
  const auto x = x_in.contiguous();
  const std::int64_t S = x.size(0), E = x.size(1), F = w.linear1_weight.size(0);
  const auto options = x.options().requires_grad(false);
  const auto w1t_tensor = rle::inference::transpose_rows(w.linear1_weight);
  const float* w1t = w1t_tensor.data_ptr<float>();
  auto out = torch::empty({S, E}, options);
  auto hidden = torch::empty({dropped ? S : kRows, F}, options);  // all rows, or a block's
  const float *px = x.data_ptr<float>(), *pb1 = w.linear1_bias.data_ptr<float>(),
              *pw2 = w.linear2_weight.data_ptr<float>(), *pb2 = w.linear2_bias.data_ptr<float>();
  float* po = out.data_ptr<float>();
  Scratch xs(static_cast<std::size_t>(S * E));
  column_sum_operands(px, S, E, xs.data());
  auto block = [&](auto count, std::int64_t i) RLE_LAMBDA {
    constexpr std::int64_t rows = decltype(count)::value;
    float* a = hidden.data_ptr<float>() + (dropped ? i * F : 0);
    for_wide(F, [&](auto v, std::int64_t f) RLE_LAMBDA {
      using V = decltype(v);
      const auto sums = column_sums<V, rows>(xs.data() + i * E, E, w1t + f, E, F);
      unroll<rows>([&](auto r) RLE_LAMBDA {
        V h = load<V>(pb1 + f) + sums[r];
        h = select(h > 0.0f, h, V{});
        store(a + r * F + f, drop ? value(mask, h, (i + r) * F + f) : h);
      });
    });
    dot_rows(a, rows, pw2, pb2, E, F, po + i * E);
  };
  std::int64_t i = 0;
  for (; i + kRows <= S; i += kRows) block(std::integral_constant<std::int64_t, kRows>{}, i);
  for (; i < S; ++i) block(std::integral_constant<std::int64_t, 1>{}, i);
  if (dropped) *dropped = hidden;
  return out;
}

// sum_i u_ie v_i (in order of the rows i) for every e into out [E, F], u [S, E] read through
// plus_zero's copy (broadcast as 0 + u) and v [S, F]: a weight gradient u^T v, the sums of
// kColumnSums e at a time kept in registers over all the rows.
inline void rows_product(const float* u, const float* v, std::int64_t S, std::int64_t E, std::int64_t F, float* out) {
  Scratch uz(static_cast<std::size_t>(S * E));
  plus_zero(u, S * E, uz.data());
  auto sums = [&](auto count, std::int64_t e) RLE_LAMBDA {
    constexpr int n = decltype(count)::value;
    for_wide(F, [&](auto lanes, std::int64_t f) RLE_LAMBDA {
      using V = decltype(lanes);
      std::array<V, n> acc{};
      for (std::int64_t i = 0; i < S; ++i) {
        const V vi = load<V>(v + i * F + f);
        unroll<n>([&](auto k) RLE_LAMBDA { acc[k] = fma(broadcast<V>(uz.data() + i * E + e + k), vi, acc[k]); });
      }
      unroll<n>([&](auto k) RLE_LAMBDA { store(out + (e + k) * F + f, acc[k]); });
    });
  };
  std::int64_t e = 0;
  for (; e + kColumnSums <= E; e += kColumnSums) sums(std::integral_constant<int, kColumnSums>{}, e);
  for (; e < E; ++e) sums(std::integral_constant<int, 1>{}, e);
}

// With g = dy W2 where the unit was active and kept (a = M relu(h) > 0: times the scale), else
// 0:  dx = g W1,  dW1 = g^T x,  db1 = sum_i g,  dW2 = dy^T a,  db2 = sum_i dy, each sum over the
// rows in order: g and dx four rows at a time, then the weight gradients (rows_product).
inline FeedForwardGrads feed_forward_backward(const torch::Tensor& dy_in, const torch::Tensor& x_in,
                                              const FeedForwardParams& w, DropoutMask mask,
                                              const torch::Tensor& dropped) {
  const float scale = mask.active() ? mask.scale : 1.0f;
  const auto dy = dy_in.contiguous(), x = x_in.contiguous();
  const std::int64_t S = x.size(0), E = x.size(1), F = w.linear1_weight.size(0);
  const auto options = x.options().requires_grad(false);
  const auto w1t_tensor = rle::inference::transpose_rows(w.linear1_weight);
  const float* w1t = w1t_tensor.data_ptr<float>();
  Scratch dw1t(static_cast<std::size_t>(E * F)), g(static_cast<std::size_t>(S * F));
  auto dx = torch::empty({S, E}, options), dw1 = torch::empty({F, E}, options), db1 = torch::zeros({F}, options);
  auto dw2 = torch::empty({E, F}, options), db2 = torch::zeros({E}, options);
  const float *pdy = dy.data_ptr<float>(), *px = x.data_ptr<float>(), *pw2 = w.linear2_weight.data_ptr<float>();
  const float* pa = dropped.data_ptr<float>();
  float *pdx = dx.data_ptr<float>(), *pdb1 = db1.data_ptr<float>(), *pdb2 = db2.data_ptr<float>();
  Scratch dys(static_cast<std::size_t>(S * E));  // dy as column_sum reads it
  column_sum_operands(pdy, S, E, dys.data());
  // g, db1 and dx of rows i .. i + rows - 1.
  auto block = [&](auto count, std::int64_t i) RLE_LAMBDA {
    constexpr std::int64_t rows = decltype(count)::value;
    const float* a = pa + i * F;
    float* gi = g.data() + i * F;
    for_wide(F, [&](auto v, std::int64_t f) RLE_LAMBDA {
      using V = decltype(v);
      V b = load<V>(pdb1 + f);
      const auto gf = column_sums<V, rows>(dys.data() + i * E, E, pw2 + f, E, F);
      unroll<rows>([&](auto r) RLE_LAMBDA {
        const V kept = select(load<V>(a + r * F + f) > 0.0f, gf[r] * scale, V{});
        store(gi + r * F + f, kept);
        b += kept;
      });
      store(pdb1 + f, b);
    });
    dot_rows(gi, rows, w1t, nullptr, E, F, pdx + i * E);
    for (std::int64_t r = 0; r < rows; ++r)
      for (std::int64_t e = 0; e < E; ++e) pdb2[e] += pdy[(i + r) * E + e];
  };
  std::int64_t i = 0;
  for (; i + kRows <= S; i += kRows) block(std::integral_constant<std::int64_t, kRows>{}, i);
  for (; i < S; ++i) block(std::integral_constant<std::int64_t, 1>{}, i);
  rows_product(px, g.data(), S, E, F, dw1t.data());
  rows_product(pdy, pa, S, E, F, dw2.data_ptr<float>());
  float* pdw1 = dw1.data_ptr<float>();
  for (std::int64_t f = 0; f < F; ++f)
    for (std::int64_t e = 0; e < E; ++e) pdw1[f * E + e] = dw1t.data()[e * F + f];
  return {.dx = dx, .dw1 = dw1, .db1 = db1, .dw2 = dw2, .db2 = db2};
}

// The gradients of y^T = W x^T + b from dL/dy in column layout (kernels.hpp): dW = dyt x into
// dw [N, K], db = dyt 1 into db [N], and dyt^T W added to dx [S, K]. Sums along S in sums8_wide's
// order, dx's over n in order.
inline void linear_backward_columns(const float* dyt, std::int64_t N, std::int64_t S, const torch::Tensor& x_in,
                                    const torch::Tensor& w, float* dw, float* db, float* dx) {
  const auto x = x_in.contiguous();
  const std::int64_t K = x.size(1);
  const auto xt_tensor = rle::inference::transpose_rows(x);  // [K, S]
  const float* xt = xt_tensor.data_ptr<float>();
  Scratch dxt(static_cast<std::size_t>(K * S)), wz(static_cast<std::size_t>(N * K));
  plus_zero(w.data_ptr<float>(), N * K, wz.data());  // W's rows broadcast as 0 + w
  for (std::int64_t n = 0; n < N; ++n) {
    const float* g = dyt + n * S;
    std::int64_t k = 0;
    for (; k + kDotColumns <= K; k += kDotColumns) {
      const auto d = dots<1, kDotColumns>(g, S, xt + k * S, S, S);
      for (std::int64_t c = 0; c < kDotColumns; ++c) dw[n * K + k + c] = d[c];
    }
    for (; k < K; ++k) dw[n * K + k] = dot(g, xt + k * S, S);
    db[n] = sum8_wide(S, [&](auto f, std::int64_t i) RLE_LAMBDA { return load<decltype(f)>(g + i); });
  }
  // dx^T's rows k .. k + R - 1 over n in order, in registers: each dy row loaded once for R of them.
  auto rows = [&](auto height, std::int64_t k) RLE_LAMBDA {
    constexpr int R = decltype(height)::value;
    for_wide(S, [&](auto f, std::int64_t i) RLE_LAMBDA {
      using F = decltype(f);
      std::array<F, R> d{};
      for (std::int64_t n = 0; n < N; ++n) {
        const F g = load<F>(dyt + n * S + i);
        unroll<R>([&](auto r) RLE_LAMBDA { d[r] = fma(broadcast<F>(wz.data() + n * K + k + r), g, d[r]); });
      }
      unroll<R>([&](auto r) RLE_LAMBDA { store(dxt.data() + (k + r) * S + i, d[r]); });
    });
  };
  std::int64_t k = 0;
  for (; k + kRows <= K; k += kRows) rows(std::integral_constant<int, kRows>{}, k);
  for (; k < K; ++k) rows(std::integral_constant<int, 1>{}, k);
  for (std::int64_t i = 0; i < S; ++i)
    for (std::int64_t k = 0; k < K; ++k) dx[i * K + k] += dxt.data()[k * S + i];
}

// y = x W^T + b for x [S, K] and the N rows of W [N, K] and b [N] at w and b, as y^T [N, S]
// (Layout::columns, what attend reads) or y [S, N] (Layout::rows): each output b_n plus the sum
// over k in order of fused multiply-adds, 16 rows of x at a time.
inline torch::Tensor linear_small(const torch::Tensor& x_in, const float* w, const float* b, std::int64_t N,
                                  Layout layout) {
  const auto x = x_in.contiguous();
  const std::int64_t S = x.size(0), K = x.size(1);
  const auto xt_tensor = rle::inference::transpose_rows(x);  // [K, S]
  const float* xt = xt_tensor.data_ptr<float>();
  const bool columns = layout == Layout::columns;
  auto out =
      torch::empty(columns ? std::initializer_list<std::int64_t>{N, S} : std::initializer_list<std::int64_t>{S, N},
                   x.options().requires_grad(false));
  float* y = out.data_ptr<float>();
  Scratch ws(static_cast<std::size_t>(N * K));
  column_sum_operands(w, N, K, ws.data());
  // Outputs n .. n + R - 1 at a time: each vector of x^T loaded once for R sums.
  auto outputs = [&](auto height, std::int64_t n) RLE_LAMBDA {
    constexpr int R = decltype(height)::value;
    for_wide(S, [&](auto f, std::int64_t i) RLE_LAMBDA {
      using F = decltype(f);
      const auto sums = column_sums<F, R>(ws.data() + n * K, K, xt + i, K, S);
      unroll<R>([&](auto r) RLE_LAMBDA {
        const F v = sums[r] + b[n + r];
        if (columns) store(y + (n + r) * S + i, v);
        else scatter(y + i * N + n + r, N, v);
      });
    });
  };
  std::int64_t n = 0;
  for (; n + kRows <= N; n += kRows) outputs(std::integral_constant<int, kRows>{}, n);
  for (; n < N; ++n) outputs(std::integral_constant<int, 1>{}, n);
  return out;
}

inline constexpr Kernels kernels{.mask_values = &mask_values,
                                 .attend = &attend,
                                 .attend_backward = &attend_backward,
                                 .attend_sequences = &attend_sequences,
                                 .attend_sequences_backward = &attend_sequences_backward,
                                 .add_norm = &add_norm,
                                 .add_norm_backward = &add_norm_backward,
                                 .add_dropout = &add_dropout,
                                 .dropout_backward = &dropout_backward,
                                 .feed_forward = &feed_forward,
                                 .feed_forward_backward = &feed_forward_backward,
                                 .linear_backward_columns = &linear_backward_columns,
                                 .linear_small = &linear_small};

}  // namespace tqn::RLE_SIMD_NS
