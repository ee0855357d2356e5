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
      k_range[2 * h] = *low, k_range[2 * h + 1] = *high;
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
          qc = n.q(h)[i] / n.root, scores = n.k(h);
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
  std::vector<float> sums(static_cast<std::size_t>(S * E));  // x + dropout(r)
  for_wide(S * E, [&](auto f, std::int64_t e) RLE_LAMBDA {
    using F = decltype(f);
    const F v = load<F>(pr + e);
    store(sums.data() + e, load<F>(px + e) + (drop ? value(mask, v, e) : v));
  });
  for (std::int64_t i = 0; i < S; ++i) {
    const float* z = sums.data() + i * E;
    double mean = 0, var = 0;
    for (std::int64_t j = 0; j < E; ++j) mean += z[j];
    mean /= static_cast<double>(E);
    for (std::int64_t j = 0; j < E; ++j) var += (z[j] - mean) * (z[j] - mean);
    const double inv = 1.0 / std::sqrt(var / static_cast<double>(E) + eps);
    ps[i] = static_cast<float>(inv);
    for (std::int64_t j = 0; j < E; ++j) {
      pn[i * E + j] = static_cast<float>((z[j] - mean) * inv);
      po[i * E + j] = pn[i * E + j] * w[j] + b[j];
    }
  }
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
  for (std::int64_t i = 0; i < S; ++i) {
    double mean_g = 0, mean_gn = 0;
    for (std::int64_t j = 0; j < E; ++j) {
      const double gj = static_cast<double>(g[i * E + j]) * w[j];
      mean_g += gj, mean_gn += gj * pn[i * E + j];
      sum_w[j] += static_cast<double>(g[i * E + j]) * pn[i * E + j], sum_b[j] += g[i * E + j];
    }
    mean_g /= static_cast<double>(E), mean_gn /= static_cast<double>(E);
    for (std::int64_t j = 0; j < E; ++j)
      px[i * E + j] =
          static_cast<float>(ps[i] * (static_cast<double>(g[i * E + j]) * w[j] - mean_g - pn[i * E + j] * mean_gn));
  }
  if (const DropoutMask mask = tape.mask; mask.active()) apply(mask, px, pr, 0, S * E);
  else std::copy(px, px + S * E, pr);
  for (std::int64_t j = 0; j < E; ++j) pw[j] = static_cast<float>(sum_w[j]), pb[j] = static_cast<float>(sum_b[j]);
  return {dx, dr, dw, db};
}

// linear2(dropout(relu(linear1(x)))) row by row: a row's hidden units stay in L1 between the two
// products. With `dropped`, keeps relu's output after dropout there.
inline torch::Tensor feed_forward(const torch::Tensor& x_in, const FeedForwardParams& w, DropoutMask mask,
                                  torch::Tensor* dropped) {
  const bool drop = mask.active();
  const auto x = x_in.contiguous();
  const std::int64_t S = x.size(0), E = x.size(1), F = w.linear1_weight.size(0);
  const auto options = x.options().requires_grad(false);
  const auto w1t = rle::inference::transposed(w.linear1_weight);
  auto out = torch::empty({S, E}, options);
  auto hidden = dropped ? torch::empty({S, F}, options) : torch::empty({F}, options);  // all rows, or one
  const float *px = x.data_ptr<float>(), *pb1 = w.linear1_bias.data_ptr<float>(),
              *pw2 = w.linear2_weight.data_ptr<float>(), *pb2 = w.linear2_bias.data_ptr<float>();
  float* po = out.data_ptr<float>();
  for (std::int64_t i = 0; i < S; ++i) {
    const float* xi = px + i * E;
    float* a = hidden.data_ptr<float>() + (dropped ? i * F : 0);
    for_wide(F, [&](auto v, std::int64_t f) RLE_LAMBDA {
      using V = decltype(v);
      V h = load<V>(pb1 + f) + column_sum<V>(xi, w1t.data() + f, E, F);
      h = select(h > 0.0f, h, V{});
      store(a + f, drop ? value(mask, h, i * F + f) : h);
    });
    for (std::int64_t c = 0; c < E; ++c) po[i * E + c] = pb2[c] + dot(pw2 + c * F, a, F);
  }
  if (dropped) *dropped = hidden;
  return out;
}

// With g = dy W2 where the unit was active and kept (a = M relu(h) > 0: times the scale), else
// 0:  dx = g W1,  dW1 = g^T x,  db1 = sum_i g,  dW2 = dy^T a,  db2 = sum_i dy, summed over the
// rows in order, four rows at a time: the weight gradients' vectors stay in registers over the
// four rows' fused multiply-adds (loaded and stored once, not per row; the same numbers).
inline FeedForwardGrads feed_forward_backward(const torch::Tensor& dy_in, const torch::Tensor& x_in,
                                              const FeedForwardParams& w, DropoutMask mask,
                                              const torch::Tensor& dropped) {
  const float scale = mask.active() ? mask.scale : 1.0f;
  const auto dy = dy_in.contiguous(), x = x_in.contiguous();
  const std::int64_t S = x.size(0), E = x.size(1), F = w.linear1_weight.size(0);
  const auto options = x.options().requires_grad(false);
  const auto w1t = rle::inference::transposed(w.linear1_weight);
  constexpr std::int64_t R = 4;
  std::vector<float> dw1t(static_cast<std::size_t>(E * F)), g(static_cast<std::size_t>(R * F));
  auto dx = torch::empty({S, E}, options), dw1 = torch::empty({F, E}, options), db1 = torch::zeros({F}, options);
  auto dw2 = torch::zeros({E, F}, options), db2 = torch::zeros({E}, options);
  const float *pdy = dy.data_ptr<float>(), *px = x.data_ptr<float>(), *pw2 = w.linear2_weight.data_ptr<float>();
  const float* pa = dropped.data_ptr<float>();
  float *pdx = dx.data_ptr<float>(), *pdb1 = db1.data_ptr<float>(), *pdw2 = dw2.data_ptr<float>(),
        *pdb2 = db2.data_ptr<float>();
  // Rows i .. i + rows - 1.
  auto block = [&](auto count, std::int64_t i) RLE_LAMBDA {
    constexpr std::int64_t rows = decltype(count)::value;
    const float *dyi = pdy + i * E, *xi = px + i * E, *a = pa + i * F;
    for_wide(F, [&](auto v, std::int64_t f) RLE_LAMBDA {
      using V = decltype(v);
      std::array<V, rows> kept;
      V b = load<V>(pdb1 + f);
      for (std::int64_t r = 0; r < rows; ++r) {
        const V gf = column_sum<V>(dyi + r * E, pw2 + f, E, F);
        kept[r] = select(load<V>(a + r * F + f) > 0.0f, gf * scale, V{});
        store(g.data() + r * F + f, kept[r]);
        b += kept[r];
      }
      store(pdb1 + f, b);
      for (std::int64_t e = 0; e < E; ++e) {
        float *dw = dw1t.data() + e * F + f, *du = pdw2 + e * F + f;
        V sw = load<V>(dw), su = load<V>(du);
        for (std::int64_t r = 0; r < rows; ++r) {
          sw = fma(V{} + xi[r * E + e], kept[r], sw);
          su = fma(V{} + dyi[r * E + e], load<V>(a + r * F + f), su);
        }
        store(dw, sw), store(du, su);
      }
    });
    for (std::int64_t r = 0; r < rows; ++r)
      for (std::int64_t e = 0; e < E; ++e)
        pdx[(i + r) * E + e] = dot(w1t.data() + e * F, g.data() + r * F, F), pdb2[e] += dyi[r * E + e];
  };
  std::int64_t i = 0;
  for (; i + R <= S; i += R) block(std::integral_constant<std::int64_t, R>{}, i);
  for (; i < S; ++i) block(std::integral_constant<std::int64_t, 1>{}, i);
  float* pdw1 = dw1.data_ptr<float>();
  for (std::int64_t f = 0; f < F; ++f)
    for (std::int64_t e = 0; e < E; ++e) pdw1[f * E + e] = dw1t[static_cast<std::size_t>(e * F + f)];
  return {dx, dw1, db1, dw2, db2};
}

// The gradients of y^T = W x^T + b from dL/dy in column layout (kernels.hpp): dW = dyt x into
// dw [N, K], db = dyt 1 into db [N], and dyt^T W added to dx [S, K]. Sums along S in sums8_wide's
// order, dx's over n in order.
inline void linear_backward_columns(const float* dyt, std::int64_t N, std::int64_t S, const torch::Tensor& x_in,
                                    const torch::Tensor& w, float* dw, float* db, float* dx) {
  const auto x = x_in.contiguous();
  const std::int64_t K = x.size(1);
  const auto xt = rle::inference::transposed(x);  // [K, S]
  const float* pw = w.data_ptr<float>();
  std::vector<float> dxt(static_cast<std::size_t>(K * S));
  for (std::int64_t n = 0; n < N; ++n) {
    const float* g = dyt + n * S;
    for (std::int64_t k = 0; k < K; ++k) dw[n * K + k] = dot(g, xt.data() + k * S, S);
    db[n] = sum8_wide(S, [&](auto f, std::int64_t i) RLE_LAMBDA { return load<decltype(f)>(g + i); });
  }
  for (std::int64_t k = 0; k < K; ++k) {
    float* d = dxt.data() + k * S;
    for (std::int64_t n = 0; n < N; ++n) {
      const float* g = dyt + n * S;
      const float weight = pw[n * K + k];
      for_wide(S, [&](auto f, std::int64_t i) RLE_LAMBDA {
        using F = decltype(f);
        store(d + i, fma(F{} + weight, load<F>(g + i), load<F>(d + i)));
      });
    }
  }
  for (std::int64_t i = 0; i < S; ++i)
    for (std::int64_t k = 0; k < K; ++k) dx[i * K + k] += dxt[static_cast<std::size_t>(k * S + i)];
}

// y = x W^T + b for x [S, K] and the N rows of W [N, K] and b [N] at w and b, as y^T [N, S]
// (Layout::columns, what attend reads) or y [S, N] (Layout::rows): each output b_n plus the sum
// over k in order of fused multiply-adds, 16 rows of x at a time.
inline torch::Tensor linear_small(const torch::Tensor& x_in, const float* w, const float* b, std::int64_t N,
                                  Layout layout) {
  const auto x = x_in.contiguous();
  const std::int64_t S = x.size(0), K = x.size(1);
  const auto xt = rle::inference::transposed(x);  // [K, S]
  const bool columns = layout == Layout::columns;
  auto out =
      torch::empty(columns ? std::initializer_list<std::int64_t>{N, S} : std::initializer_list<std::int64_t>{S, N},
                   x.options().requires_grad(false));
  float* y = out.data_ptr<float>();
  for (std::int64_t n = 0; n < N; ++n)
    for_wide(S, [&](auto f, std::int64_t i) RLE_LAMBDA {
      using F = decltype(f);
      const F v = column_sum<F>(w + n * K, xt.data() + i, K, S) + b[n];
      if (columns) {
        store(y + n * S + i, v);
      } else if constexpr (std::is_same_v<F, float>) {
        y[i * N + n] = v;
      } else {
        float lanes[16];
        store(lanes, v);
        for (int l = 0; l < 16; ++l) y[(i + l) * N + n] = lanes[l];
      }
    });
  return out;
}

inline constexpr Kernels kernels{&mask_values,       &attend,       &attend_backward,       &add_norm,
                                 &add_norm_backward, &feed_forward, &feed_forward_backward, &linear_backward_columns,
                                 &linear_small};

}  // namespace tqn::RLE_SIMD_NS
