// The TQN's fused path: hand-written kernels, each with its backward pass, for what a TQN training
// step spends most of its time on as LibTorch ops (many small ops on [B, d_model] tensors, and
// the [heads, B, B] attention weights): dropout masks, the attention over the minibatch, add &
// norm, the feed-forward block, and a whole layer over them as one autograd Function. Each equals
// the op-by-op form in tqn.cpp up to float rounding (tests/unit/test_networks.cpp) and draws from
// LibTorch's generator at the same points. Included by tqn.cpp (and the unit test).
#pragma once

#include <ATen/CPUGeneratorImpl.h>
#include <ATen/core/LegacyTypeDispatch.h>
#include <torch/csrc/autograd/custom_function.h>
#include <torch/types.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <initializer_list>
#include <limits>
#include <mutex>
#include <type_traits>
#include <vector>

#include "rle/inference.hpp"
#include "rle/simd.hpp"

namespace tqn {

using namespace rle::simd;

// The kernels are written on rle/simd.hpp's 16-float vectors and compiled per CPU (the note there:
// all clones give the same numbers). Their terms are generic over F = float (one element) or f16
// (16 consecutive ones).

// The element indices first, first + 1, ... as 32-bit integers.
template <class F>
RLE_INLINE auto indices(std::int64_t first) {
  const auto e = static_cast<std::uint32_t>(first);
  if constexpr (std::is_same_v<F, float>) return e;
  else return e + u16{0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15};
}
// 2^n for integral n in [-126, 127].
RLE_INLINE float pow2(float n) { return std::bit_cast<float>((static_cast<std::int32_t>(n) + 127) << 23); }
RLE_INLINE f16 pow2(f16 n) { return reinterpret_cast<f16>((__builtin_convertvector(n, i16) + 127) << 23); }

// The dropout masks: one seed per mask from LibTorch's generator (so runs stay reproducible and
// resumable through the engine's checkpoint of it), expanded with a counter-based hash. The seed
// is what torch::randint(INT64_MAX, {1}) draws (random64() modulo the range: its CPU kernel for
// ranges of 2^32 and more; unit-tested), without the op's dispatch, about a microsecond.
inline std::uint64_t dropout_seed() {
  auto generator = at::detail::getDefaultCPUGenerator();
  std::lock_guard<std::mutex> lock(generator.mutex());
  return at::check_generator<at::CPUGeneratorImpl>(generator)->random64() %
         static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max());
}

// Element e of a mask is kept when hash(e) < keep: Wellons' lowbias32 of e keyed by the seed's
// halves (xor, times an odd number), a bijection of e per seed. 32-bit arithmetic, so the loops
// over elements vectorize (masks have fewer than 2^32 elements).
struct DropoutMask {
  std::uint64_t seed;
  std::uint32_t lo, hi, keep;
  float scale;

  DropoutMask(std::uint64_t s, double p)
      : seed(s), lo(static_cast<std::uint32_t>(s)), hi(static_cast<std::uint32_t>(s >> 32) | 1),
        keep(static_cast<std::uint32_t>(std::min((1.0 - p) * 4294967296.0, 4294967295.0))),
        scale(p < 1 ? static_cast<float>(1.0 / (1.0 - p)) : 0.0f) {}  // p = 1: all dropped, 0 (not 0 * inf)

  template <class U>
  RLE_INLINE static U mix(U x) {
    x ^= x >> 16;
    x *= 0x7feb352dU;
    x ^= x >> 15;
    x *= 0x846ca68bU;
    return x ^ (x >> 16);
  }
  RLE_INLINE bool kept(std::int64_t e) const { return mix((static_cast<std::uint32_t>(e) ^ lo) * hi) < keep; }

  // x times the mask value of element e (or of e, e + 1, ...): scale or 0. x * scale is taken
  // whether kept or not, so that loops load x unmasked.
  template <class F>
  RLE_INLINE F value(F x, std::int64_t e) const {
    return masked(x * scale, e);
  }
  // x where element e (or e, e + 1, ...) is kept, else 0.
  template <class F>
  RLE_INLINE F masked(F x, std::int64_t e) const {
    return keeps<F>(e) ? x : F{};
  }
  // Whether element e (or e, e + 1, ...) is kept: a bool, or a vector of lane masks.
  template <class F>
  RLE_INLINE auto keeps(std::int64_t e) const {
    return mix((indices<F>(e) ^ lo) * hi) < keep;
  }
  // out[j] = value(x[j], first + j) for j in [0, n).
  RLE_INLINE void apply(const float* x, float* out, std::int64_t first, std::int64_t n) const {
    for_wide(n, [&](auto f, std::int64_t j) RLE_LAMBDA { store(out + j, value(load<decltype(f)>(x + j), first + j)); });
  }
};


// Inverted dropout with DropoutMask.
RLE_VECTOR_CLONES inline torch::Tensor fast_dropout(const torch::Tensor& x, double p, bool training) {
  if (!training || p == 0) return x;
  if (p >= 1) return torch::zeros_like(x);
  auto mask = torch::empty(x.sizes(), x.options().requires_grad(false));
  float* m = mask.data_ptr<float>();
  const DropoutMask dropout(dropout_seed(), p);
  for (std::int64_t e = 0, n = mask.numel(); e < n; ++e) m[e] = dropout.kept(e) ? dropout.scale : 0.0f;
  return x * mask;
}

// exp(x) for x <= 0 (Cephes' expf: range reduction by ln 2 and a degree-6 polynomial, about 1 ulp,
// evaluated with fused multiply-adds), branch-free so that the loops that call it vectorize; 0
// below -87.
template <class F>
RLE_INLINE F exp_nonpositive(F x) {
  const F c = x < -87.0f ? F{} - 87.0f : x;
  const F n = (c * 1.44269504088896341f + 12582912.0f) - 12582912.0f;  // round to nearest
  const F r = fma(n, F{} + 2.12194440e-4f, fma(n, F{} - 0.693359375f, c));
  F y = fma(F{} + 1.9875691500e-4f, r, F{} + 1.3981999507e-3f);
  y = fma(y, r, F{} + 8.3334519073e-3f);
  y = fma(y, r, F{} + 4.1665795894e-2f);
  y = fma(y, r, F{} + 1.6666665459e-1f);
  y = fma(y, r, F{} + 5.0000001201e-1f);
  y = fma(y * r, r, r + 1.0f);
  return x > -87.0f ? y * pow2(n) : F{};
}

inline float head_max(float q, float k_low, float k_high) { return q >= 0 ? q * k_high : q * k_low; }

RLE_INLINE float max8(const float* a, std::int64_t n) {
  float top[8];
  std::fill(top, top + 8, a[0]);
  std::int64_t j = 0;
  for (; j + 8 <= n; j += 8)
    for (int l = 0; l < 8; ++l) top[l] = top[l] > a[j + l] ? top[l] : a[j + l];
  for (; j < n; ++j) top[0] = top[0] > a[j] ? top[0] : a[j];
  return *std::max_element(top, top + 8);
}

// What a layer's forward keeps for its backward pass: pushed in forward order, popped in reverse.
struct Tape {
  std::vector<torch::Tensor> tensors;
  std::vector<std::int64_t> seeds;
  void push(std::initializer_list<torch::Tensor> list) { tensors.insert(tensors.end(), list); }
  torch::Tensor pop() {
    auto t = std::move(tensors.back());
    tensors.pop_back();
    return t;
  }
  std::uint64_t pop_seed() {
    const auto seed = seeds.back();
    seeds.pop_back();
    return static_cast<std::uint64_t>(seed);
  }
};

// Scaled dot-product attention of S queries over L keys in each of H heads, with inverted dropout
// on the attention weights: LibTorch's reshape/bmm/softmax/dropout/bmm as one kernel with its
// backward pass, the unfused path's op count being what a TQN training step spends most on.
// Column layout, as the projections (W x^T + b, in Layer) give it: qt [E, S], kt and vt [E, L],
// E = H D, each row contiguous (any row stride), so that the loops over keys read contiguous
// memory. The masks are fast_dropout's over the weights [H, S, L], drawn at the same point of the
// generator's stream, so the fused and the op-by-op attention differ by float rounding alone
// (unit-tested to 1e-6).
//
// Each row is one pass over the keys: with P_ij = e_ij / sum_l e_il, e_ij = exp(s_ij - max_l s_il),
// and M the mask (scale or 0), O_i = sum_j M_ij P_ij v_j = scale sum_{j kept} e_ij v_j / sum_l e_il.
// The backward pass needs P and M: the tape keeps e with its sign bit set where dropped (e >= 0,
// so |e| and the sign are both exact) and each row's 1 / sum, one [H, S, L] buffer written once.
struct Attend {
  // Returns the attended values [S, E]. With a tape (there is a backward pass: not for the target
  // network), pushes the signed e [H, S, L] and the rows' 1 / sum [H, S].
  RLE_WIDE_CLONES static torch::Tensor forward(const torch::Tensor& qt, const torch::Tensor& kt, const torch::Tensor& vt,
                                               std::int64_t heads, double p, Tape* tape) {
    const Shape n(qt, kt, vt, heads);
    const bool keep = tape != nullptr;
    const DropoutMask mask(p > 0 ? dropout_seed() : 0, p);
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
    // The rows, compiled with dropout and without, storing e and not: GCC kept `p > 0` in the hot
    // loops, reloaded and tested per vector (perf annotate).
    auto attend = [&](auto dropout, auto storing) RLE_LAMBDA {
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
              const auto k = mask.keeps<F>(row + j);
              if constexpr (store_e) store(pe + j, k ? e : -e);
              return std::array{e, k ? e : F{}};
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
            o[i * n.E + c] = sum8_wide(n.L, [&](auto f, std::int64_t j) RLE_LAMBDA {
                               using F = decltype(f);
                               return kept_part(load<F>(pe + j)) * load<F>(vd + j);
                             }) /
                             sum * scale;
          }
        }
    };
    const bool store_e = keep || n.D > 1;
    if (p > 0 && store_e) attend(std::true_type{}, std::true_type{});
    else if (p > 0) attend(std::true_type{}, std::false_type{});
    else if (store_e) attend(std::false_type{}, std::true_type{});
    else attend(std::false_type{}, std::false_type{});
    if (keep) tape->push({numerators, inverses});
    return out;
  }

  // With u = |e| (the tape's), c_i = 1 / sum_l u_il, P = c u, A = M P and O_i = sum_j A_ij v_j:
  //   dv_j = sum_i A_ij dO_i,  dP_ij = M_ij (dO_i . v_j),  dS_ij = P_ij (dP_ij - sum_l P_il dP_il),
  //   dq_i = sum_j dS_ij k_j / sqrt(D),  dk_j = sum_i dS_ij q_i / sqrt(D),
  // with c_i taken out of the sums over j. Writes dq, dk and dv in the column layout of q, k and v:
  // into dqt [E, S] and, adding to what they hold (zeros), dkt and dvt [E, L], each row contiguous.
  RLE_WIDE_CLONES static void backward(const torch::Tensor& d_out_in, const torch::Tensor& qt, const torch::Tensor& kt,
                                       const torch::Tensor& vt, std::int64_t heads, double p, Tape& tape,
                                       const torch::Tensor& dqt, const torch::Tensor& dkt, const torch::Tensor& dvt) {
    const auto inverses = tape.pop(), numerators = tape.pop();
    const Shape n(qt, kt, vt, heads), d(dqt, dkt, dvt, heads);
    const auto d_out = d_out_in.contiguous();
    const float *go = d_out.data_ptr<float>(), *e0 = numerators.data_ptr<float>(), *inv0 = inverses.data_ptr<float>();
    std::vector<float> d_weight(static_cast<std::size_t>(n.D == 1 ? 0 : n.L));
    auto rows = [&](auto dropout) RLE_LAMBDA {
      constexpr bool drop = decltype(dropout)::value;
      const float scale = DropoutMask(0, p).scale;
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
                        sum8_wide(n.L, [&](auto f, std::int64_t j) RLE_LAMBDA {
                          using F = decltype(f);
                          const F e = load<F>(pe + j), u = drop ? magnitude(e) : e, v = load<F>(vc + j);
                          const F dp = drop ? (e > 0.0f ? (scale * g) * v : F{}) : g * v;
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
            if constexpr (drop) store(dp + j, g = e > 0.0f ? g * scale : F{});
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
    if (p > 0) rows(std::true_type{});
    else rows(std::false_type{});
  }

 private:
  // A signed numerator of the tape (or the forward pass's row buffer) where kept, else 0.
  template <class F>
  RLE_INLINE static F kept_part(F e) {
    return e > 0.0f ? e : F{};
  }

  // The sizes, and the rows of q, k and v: row c holds dimension c of every query or key.
  struct Shape {
    Shape(const torch::Tensor& qt, const torch::Tensor& kt, const torch::Tensor& vt, std::int64_t heads)
        : S(qt.size(1)), L(kt.size(1)), E(qt.size(0)), H(heads), D(E / H),
          root(static_cast<float>(std::sqrt(static_cast<double>(D)))), q_(qt), k_(kt), v_(vt) {}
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
};

// LayerNorm(x + dropout(r)) over the last dimension (post-norm's "add & norm"), as one kernel with
// its backward pass: a transformer layer has two or three, each 5 LibTorch ops forward and as many
// backward on [B, d_model] tensors of a few hundred elements. The mask is fast_dropout's over r,
// drawn at the same point of the generator's stream, and applied to all rows in one vectorized
// pass; statistics in double (LibTorch: float).
struct AddNorm {
  // With a tape, pushes the normalized rows and their 1 / std, and the mask's seed.
  RLE_WIDE_CLONES static torch::Tensor forward(const torch::Tensor& x_in, const torch::Tensor& r_in, const torch::Tensor& weight,
                                               const torch::Tensor& bias, double p, double eps, Tape* tape) {
    const bool drop = p > 0;
    const DropoutMask mask(drop ? dropout_seed() : 0, p);
    const auto x = x_in.contiguous(), r = r_in.contiguous();
    const auto S = x.size(0), E = x.size(1);
    const auto options = x.options().requires_grad(false);
    auto out = torch::empty({S, E}, options), normalized = torch::empty({S, E}, options), rstd = torch::empty({S}, options);
    const float *px = x.data_ptr<float>(), *pr = r.data_ptr<float>(), *w = weight.data_ptr<float>(), *b = bias.data_ptr<float>();
    float *po = out.data_ptr<float>(), *pn = normalized.data_ptr<float>(), *ps = rstd.data_ptr<float>();
    std::vector<float> sums(static_cast<std::size_t>(S * E));  // x + dropout(r)
    for_wide(S * E, [&](auto f, std::int64_t e) RLE_LAMBDA {
      using F = decltype(f);
      const F v = load<F>(pr + e);
      store(sums.data() + e, load<F>(px + e) + (drop ? mask.value(v, e) : v));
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
    if (tape) {
      tape->push({normalized, rstd});
      tape->seeds.push_back(static_cast<std::int64_t>(mask.seed));
    }
    return out;
  }

  // With n = (z - mean) rstd and y = n w + b:  dw = sum_i dy n,  db = sum_i dy,
  // dz = rstd (g - mean_j g - n mean_j(g n)) with g = dy w;  dx = dz,  dr = M dz.
  // Returns dx, dr, dw, db.
  RLE_WIDE_CLONES static std::array<torch::Tensor, 4> backward(const torch::Tensor& dy_in, const torch::Tensor& weight,
                                                               double p, Tape& tape) {
    const DropoutMask mask(tape.pop_seed(), p);
    const auto rstd = tape.pop(), normalized = tape.pop();
    const auto dy = dy_in.contiguous();
    const auto S = normalized.size(0), E = normalized.size(1);
    auto dx = torch::empty({S, E}, normalized.options()), dr = torch::empty({S, E}, normalized.options());
    auto dw = torch::zeros({E}, normalized.options()), db = torch::zeros({E}, normalized.options());
    const float *pn = normalized.data_ptr<float>(), *ps = rstd.data_ptr<float>(), *w = weight.data_ptr<float>();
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
        px[i * E + j] = static_cast<float>(ps[i] * (static_cast<double>(g[i * E + j]) * w[j] - mean_g - pn[i * E + j] * mean_gn));
    }
    if (p > 0) mask.apply(px, pr, 0, S * E);
    else std::copy(px, px + S * E, pr);
    for (std::int64_t j = 0; j < E; ++j) pw[j] = static_cast<float>(sum_w[j]), pb[j] = static_cast<float>(sum_b[j]);
    return {dx, dr, dw, db};
  }
};

// linear2(dropout(relu(linear1(x)))), the feed-forward block, row by row: a row's hidden units
// [feedforward] stay in L1 between the two products, and so do the weight gradients of the
// backward pass (OpenBLAS, at these shapes, K or N = d_model of 4 to 8, packs more than it
// multiplies, and LibTorch dispatches per op: 27 -> 17 us per forward on Acrobot's). Sums in a
// fixed order, on 16-float vectors as the attention's. The mask is fast_dropout's over relu's output
// [B, feedforward], drawn at the same point of the stream.
struct FeedForward {
  // With a tape, pushes relu's output after dropout.
  RLE_WIDE_CLONES static torch::Tensor forward(const torch::Tensor& x_in, const torch::Tensor& w1, const torch::Tensor& b1,
                                               const torch::Tensor& w2, const torch::Tensor& b2, double p, Tape* tape) {
    const bool drop = p > 0;
    const DropoutMask mask(drop ? dropout_seed() : 0, p);
    const auto x = x_in.contiguous();
    const std::int64_t S = x.size(0), E = x.size(1), F = w1.size(0);
    const auto options = x.options().requires_grad(false);
    const auto w1t = rle::inference::transposed(w1);
    auto out = torch::empty({S, E}, options);
    auto dropped = tape ? torch::empty({S, F}, options) : torch::empty({F}, options);  // all rows, or one
    const float *px = x.data_ptr<float>(), *pb1 = b1.data_ptr<float>(), *pw2 = w2.data_ptr<float>(), *pb2 = b2.data_ptr<float>();
    float* po = out.data_ptr<float>();
    for (std::int64_t i = 0; i < S; ++i) {
      const float* xi = px + i * E;
      float* a = dropped.data_ptr<float>() + (tape ? i * F : 0);
      for_wide(F, [&](auto v, std::int64_t f) RLE_LAMBDA {
        using V = decltype(v);
        V h = load<V>(pb1 + f) + column_sum<V>(xi, w1t.data() + f, E, F);
        h = h > 0.0f ? h : V{};
        store(a + f, drop ? mask.value(h, i * F + f) : h);
      });
      for (std::int64_t c = 0; c < E; ++c) po[i * E + c] = pb2[c] + dot(pw2 + c * F, a, F);
    }
    if (tape) tape->push({dropped});
    return out;
  }

  // With g = dy W2 where the unit was active and kept (a = M relu(h) > 0: times the scale), else
  // 0:  dx = g W1,  dW1 = g^T x,  db1 = sum_i g,  dW2 = dy^T a,  db2 = sum_i dy, summed over the
  // rows in order, four rows at a time: the weight gradients' vectors stay in registers over the
  // four rows' fused multiply-adds (loaded and stored once, not per row; the same numbers). Returns
  // dx, dw1, db1, dw2, db2.
  RLE_WIDE_CLONES static std::array<torch::Tensor, 5> backward(const torch::Tensor& dy_in, const torch::Tensor& x_in,
                                                               const torch::Tensor& w1, const torch::Tensor& w2,
                                                               double p, Tape& tape) {
    const auto dropped = tape.pop();
    const float scale = p > 0 ? DropoutMask(0, p).scale : 1.0f;
    const auto dy = dy_in.contiguous(), x = x_in.contiguous();
    const std::int64_t S = x.size(0), E = x.size(1), F = w1.size(0);
    const auto options = x.options().requires_grad(false);
    const auto w1t = rle::inference::transposed(w1);
    constexpr std::int64_t R = 4;
    std::vector<float> dw1t(static_cast<std::size_t>(E * F)), g(static_cast<std::size_t>(R * F));
    auto dx = torch::empty({S, E}, options), dw1 = torch::empty({F, E}, options), db1 = torch::zeros({F}, options);
    auto dw2 = torch::zeros({E, F}, options), db2 = torch::zeros({E}, options);
    const float *pdy = dy.data_ptr<float>(), *px = x.data_ptr<float>(), *pw2 = w2.data_ptr<float>();
    const float* pa = dropped.data_ptr<float>();
    float *pdx = dx.data_ptr<float>(), *pdb1 = db1.data_ptr<float>(), *pdw2 = dw2.data_ptr<float>(), *pdb2 = db2.data_ptr<float>();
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
          kept[r] = load<V>(a + r * F + f) > 0.0f ? gf * scale : V{};
          store(g.data() + r * F + f, kept[r]);
          b += kept[r];
        }
        store(pdb1 + f, b);
        for (std::int64_t e = 0; e < E; ++e) {
          float *w = dw1t.data() + e * F + f, *u = pdw2 + e * F + f;
          V sw = load<V>(w), su = load<V>(u);
          for (std::int64_t r = 0; r < rows; ++r) {
            sw = fma(V{} + xi[r * E + e], kept[r], sw);
            su = fma(V{} + dyi[r * E + e], load<V>(a + r * F + f), su);
          }
          store(w, sw), store(u, su);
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

};

// The gradients of a linear map of d_model-sized rows, y^T = W x^T + b, from dL/dy in column
// layout (as the projections give it and Attend::backward writes it): for dyt [N, S] (row c
// holds dL/dy_c of every row of x; rows contiguous, row stride S), x [S, K] and W [N, K] (rows
// contiguous), dW = dyt x into dw [N, K] and db = dyt 1 into db [N], and dyt^T W added to dx
// [S, K] (contiguous). LibTorch's mm, sum and addmm cost a few microseconds each in dispatch for
// a microsecond of arithmetic at these sizes (N, K of 4 to 24). Sums along S in sums8_wide's order,
// dx's over n in order.
RLE_WIDE_CLONES inline void linear_backward_columns(const float* dyt, std::int64_t N, std::int64_t S, const torch::Tensor& x_in,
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

// A linear map of d_model-sized rows, y = x W^T + b, for x [S, K] (rows contiguous) and the N rows
// of W [N, K] and b [N] at w and b, as y^T [N, S] (Layout::columns, what Attend reads) or y [S, N]
// (Layout::rows). Each output is b_n plus the sum over k in order of fused multiply-adds, 16 rows of
// x at a time. LibTorch's addmm costs more in dispatch and OpenBLAS's packing than in arithmetic at
// these sizes (N, K of 4 to 24), and its rounding depends on the CPU's OpenBLAS kernel.
enum class Layout { columns, rows };
RLE_WIDE_CLONES inline torch::Tensor linear_small(const torch::Tensor& x_in, const float* w, const float* b, std::int64_t N,
                                                  Layout layout) {
  const auto x = x_in.contiguous();
  const std::int64_t S = x.size(0), K = x.size(1);
  const auto xt = rle::inference::transposed(x);  // [K, S]
  const bool columns = layout == Layout::columns;
  auto out = torch::empty(columns ? std::initializer_list<std::int64_t>{N, S} : std::initializer_list<std::int64_t>{S, N},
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
        for (int l = 0; l < 16; ++l) y[(i + l) * N + n] = v[l];
      }
    });
  return out;
}

// One post-norm transformer layer, PyTorch's nn.TransformerEncoderLayer (no memory) or
// nn.TransformerDecoderLayer, as one autograd Function over the kernels above, so that a training
// step has one graph node per layer instead of one per op:
//   x = norm1(x + drop(self_attn(x)));  [x = norm2(x + drop(cross_attn(x, memory)));]
//   x = norm_last(x + drop(linear2(drop(relu(linear1(x))))))
// with attn(x, m) = out_proj(attend(x W_q + b_q, m W_k + b_k, m W_v + b_v)) and W = in_proj_weight.
// params: for each attention (self, then cross) in_proj_weight, in_proj_bias, out_proj.weight,
// out_proj.bias and its norm's weight and bias; then linear1's weight and bias, linear2's, the last
// norm's. The masks are drawn in the order of the op-by-op form.
class Layer : public torch::autograd::Function<Layer> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x,
                               const c10::optional<torch::Tensor>& memory, torch::TensorList params, std::int64_t heads,
                               double p) {
    Tape tape;
    at::AutoDispatchBelowADInplaceOrView below_autograd;  // autograd's bookkeeping skipped: this is the node
    auto out = run(x, memory.value_or(torch::Tensor()), params, heads, p, &tape);
    ctx->save_for_backward(params.vec());
    ctx->saved_data["tensors"] = tape.tensors;
    ctx->saved_data["seeds"] = tape.seeds;
    ctx->saved_data["heads"] = heads;
    ctx->saved_data["p"] = p;
    return out;
  }

  // The forward pass itself; without a tape (no backward pass to come), it keeps nothing.
  static torch::Tensor run(torch::Tensor x, const torch::Tensor& memory, torch::TensorList w, std::int64_t heads,
                           double p, Tape* tape) {
    const std::int64_t E = x.size(1);
    for (std::size_t a = 0; a < (w.size() - 6) / 6; ++a) {
      const auto* in = &w[6 * a];  // in_proj weight, bias; out_proj weight, bias; norm weight, bias
      torch::Tensor q, k, v, projected, kv;
      const float *pw = in[0].data_ptr<float>(), *pb = in[1].data_ptr<float>();
      if (a == 0) {
        projected = linear_small(x, pw, pb, 3 * E, Layout::columns);
        q = projected.narrow(0, 0, E), k = projected.narrow(0, E, E), v = projected.narrow(0, 2 * E, E);
      } else {
        projected = q = linear_small(x, pw, pb, E, Layout::columns);
        kv = linear_small(memory, pw + E * E, pb + E, 2 * E, Layout::columns);
        k = kv.narrow(0, 0, E), v = kv.narrow(0, E, E);
      }
      const auto attended = Attend::forward(q, k, v, heads, p, tape);
      const auto r = linear_small(attended, in[2].data_ptr<float>(), in[3].data_ptr<float>(), E, Layout::rows);
      if (tape) tape->push(a == 0 ? std::initializer_list<torch::Tensor>{x, projected, attended}
                                  : std::initializer_list<torch::Tensor>{x, memory, projected, kv, attended});
      x = AddNorm::forward(x, r, in[4], in[5], p, 1e-5, tape);
    }
    const auto* ff = &w[w.size() - 6];  // linear1 weight, bias; linear2 weight, bias; last norm
    const auto r = FeedForward::forward(x, ff[0], ff[1], ff[2], ff[3], p, tape);
    if (tape) tape->push({x});
    return AddNorm::forward(x, r, ff[4], ff[5], p, 1e-5, tape);
  }

  // Each block's backward in reverse: the norm's (dx to the residual, dr to the block), then the
  // block's. A block's input gets the sum of both.
  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx, torch::autograd::tensor_list grads) {
    const auto w = ctx->get_saved_variables();
    at::AutoDispatchBelowADInplaceOrView below_autograd;
    Tape tape{ctx->saved_data["tensors"].toTensorVector(), ctx->saved_data["seeds"].toIntVector()};
    const auto heads = ctx->saved_data["heads"].toInt();
    const double p = ctx->saved_data["p"].toDouble();
    const std::size_t attentions = (w.size() - 6) / 6;
    std::vector<torch::Tensor> dw(w.size());
    torch::Tensor d_memory;

    const std::size_t f = w.size() - 6;
    auto [dx, dr, dnw, dnb] = AddNorm::backward(grads[0], w[f + 4], p, tape);
    dw[f + 4] = dnw, dw[f + 5] = dnb;
    const auto ff_in = tape.pop();
    const auto d_ff = FeedForward::backward(dr, ff_in, w[f], w[f + 2], p, tape);
    dx.add_(d_ff[0]);
    for (int i = 0; i < 4; ++i) dw[f + static_cast<std::size_t>(i)] = d_ff[static_cast<std::size_t>(i) + 1];

    for (std::size_t a = attentions; a-- > 0;) {
      const std::size_t b = 6 * a;
      auto [d_in, d_r, d_nw, d_nb] = AddNorm::backward(dx, w[b + 4], p, tape);
      dw[b + 4] = d_nw, dw[b + 5] = d_nb;
      const auto attended = tape.pop();
      const auto kv = a == 0 ? torch::Tensor() : tape.pop();
      const auto projected = tape.pop();
      const auto memory = a == 0 ? torch::Tensor() : tape.pop();
      const auto x = tape.pop();
      const auto S = x.size(0), E = x.size(1);
      const auto options = x.options().requires_grad(false);
      // The out-projection's, then the attention's, then the projections' gradients.
      auto d_attended = torch::zeros({S, E}, options);
      dw[b + 2] = torch::empty({E, E}, options), dw[b + 3] = torch::empty({E}, options);
      linear_backward_columns(rle::inference::transposed(d_r).data(), E, S, attended, w[b + 2], dw[b + 2].data_ptr<float>(),
                              dw[b + 3].data_ptr<float>(), d_attended.data_ptr<float>());
      // dL/d(W x^T + b) in its column layout, for q, k and v.
      auto d_projected = torch::zeros({(a == 0 ? 3 : 1) * E, S}, options);
      auto d_kv = a == 0 ? d_projected.narrow(0, E, 2 * E) : torch::zeros({2 * E, memory.size(0)}, options);
      auto dq = d_projected.narrow(0, 0, E), dk = d_kv.narrow(0, 0, E), dv = d_kv.narrow(0, E, E);
      dw[b] = torch::empty({3 * E, E}, options), dw[b + 1] = torch::empty({3 * E}, options);
      float *pw = dw[b].data_ptr<float>(), *pb = dw[b + 1].data_ptr<float>();
      dx = d_in;  // the residual's gradient, to which the projections' is added
      if (a == 0) {
        Attend::backward(d_attended, projected.narrow(0, 0, E), projected.narrow(0, E, E), projected.narrow(0, 2 * E, E),
                         heads, p, tape, dq, dk, dv);
        linear_backward_columns(d_projected.data_ptr<float>(), 3 * E, S, x, w[b], pw, pb, dx.data_ptr<float>());
      } else {
        Attend::backward(d_attended, projected, kv.narrow(0, 0, E), kv.narrow(0, E, E), heads, p, tape, dq, dk, dv);
        linear_backward_columns(dq.data_ptr<float>(), E, S, x, w[b].narrow(0, 0, E), pw, pb, dx.data_ptr<float>());
        d_memory = torch::zeros({memory.size(0), E}, options);
        linear_backward_columns(d_kv.data_ptr<float>(), 2 * E, memory.size(0), memory, w[b].narrow(0, E, 2 * E),
                                pw + E * E, pb + E, d_memory.data_ptr<float>());
      }
    }
    torch::autograd::tensor_list out{dx, d_memory};
    out.insert(out.end(), dw.begin(), dw.end());
    out.emplace_back();  // heads
    out.emplace_back();  // p
    return out;
  }
};

}  // namespace tqn
