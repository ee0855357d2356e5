// The TQN's fused path: hand-written kernels, each with its backward pass, for what a TQN training
// step spends most of its time on as LibTorch ops (many small ops on [B, d_model] tensors, and
// the [heads, B, B] attention weights): dropout masks, the attention over the minibatch, add &
// norm, the feed-forward block. Each equals the op-by-op form in tqn.cpp up to float rounding
// (tests/unit/test_networks.cpp) and draws from LibTorch's generator at the same points. Included
// by tqn.cpp alone.
#pragma once

#include <ATen/CPUGeneratorImpl.h>
#include <torch/csrc/autograd/custom_function.h>
#include <torch/types.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <mutex>
#include <type_traits>
#include <vector>

#include "rle/inference.hpp"

namespace tqn {

// The dropout and attention kernels are compiled for AVX-512, AVX2 and the x86-64 baseline, and
// the loader picks one by CPU. All give the same numbers: there is no FMA contraction
// (-ffp-contract=off), the hot loops are written on 16-float vectors (GCC's vector extensions: one
// AVX-512 register, two AVX2 or four SSE ones) whose lanes each do the scalar code's operations,
// and every reduction has the same 8-way order whatever the vector width.
// RLE_WIDE_CLONES adds AVX-512 for the kernels written on f16 (it makes the autovectorized ones
// slower here).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define RLE_VECTOR_CLONES __attribute__((target_clones("avx2", "default")))
#define RLE_WIDE_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define RLE_VECTOR_CLONES
#define RLE_WIDE_CLONES
#endif
// For the loops that the clones call: inlined, so that they are compiled for the clone's target.
#define RLE_INLINE inline __attribute__((always_inline))

using f16 = float __attribute__((vector_size(64)));
using i16 = std::int32_t __attribute__((vector_size(64)));
using u16 = std::uint32_t __attribute__((vector_size(64)));
using f8 = float __attribute__((vector_size(32)));

// The kernels' terms are generic over F = float (one element) or f16 (16 consecutive ones).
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
        scale(static_cast<float>(1.0 / (1.0 - p))) {}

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
    const F y = x * scale;
    return mix((indices<F>(e) ^ lo) * hi) < keep ? y : F{};
  }
  // out[j] = value(x[j], first + j) for j in [0, n).
  RLE_INLINE void apply(const float* x, float* out, std::int64_t first, std::int64_t n) const {
    for (std::int64_t j = 0; j < n; ++j) out[j] = value(x[j], first + j);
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

// exp(x) for x <= 0 (Cephes' expf: range reduction by ln 2 and a degree-6 polynomial, about 1 ulp),
// branch-free so that the compiler vectorizes the loops that call it; 0 below -87.
template <class F>
RLE_INLINE F exp_nonpositive(F x) {
  const F c = x < -87.0f ? F{} - 87.0f : x;
  const F n = (c * 1.44269504088896341f + 12582912.0f) - 12582912.0f;  // round to nearest
  F r = c - n * 0.693359375f;
  r = r + n * 2.12194440e-4f;
  F y = F{} + 1.9875691500e-4f;
  y = y * r + 1.3981999507e-3f;
  y = y * r + 8.3334519073e-3f;
  y = y * r + 4.1665795894e-2f;
  y = y * r + 1.6666665459e-1f;
  y = y * r + 5.0000001201e-1f;
  y = y * r * r + r + 1.0f;
  return x > -87.0f ? y * pow2(n) : F{};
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

// sum8 of term(F, j), the terms generic over F (a float j, or f16 with the terms j .. j + 15), in
// sum8's order: 16 at a time, adding the two halves to the 8 partial sums in turn.
template <class Term>
RLE_INLINE float sum8_wide(std::int64_t n, Term term) {
  f8 chains{};
  std::int64_t j = 0;
  for (; j + 16 <= n; j += 16) {
    const f16 t = term(f16{}, j);
    chains += __builtin_shufflevector(t, t, 0, 1, 2, 3, 4, 5, 6, 7);
    chains += __builtin_shufflevector(t, t, 8, 9, 10, 11, 12, 13, 14, 15);
  }
  float acc[8];
  std::memcpy(acc, &chains, sizeof acc);
  for (; j + 8 <= n; j += 8)
    for (int l = 0; l < 8; ++l) acc[l] += term(0.0f, j + l);
  for (; j < n; ++j) acc[0] += term(0.0f, j);
  return ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
}

RLE_INLINE float dot8(const float* a, const float* b, std::int64_t n) {
  return sum8(n, [&](std::int64_t j) { return a[j] * b[j]; });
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

// Scaled dot-product attention of S queries over L keys in each of H heads, with inverted dropout
// on the attention weights: LibTorch's reshape/bmm/softmax/dropout/bmm as one kernel with its
// backward pass, the unfused path's op count being what a TQN training step spends most on.
// q [S, E], k and v [L, E] (any row stride, unit column stride), E = H D. The masks are
// fast_dropout's over the weights [H, S, L], drawn at the same point of the generator's stream, so
// the fused and the op-by-op attention differ by float rounding alone (unit-tested to 1e-6).
class Attend : public torch::autograd::Function<Attend> {
 public:
  RLE_WIDE_CLONES static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& q,
                                                 const torch::Tensor& k, const torch::Tensor& v, std::int64_t heads,
                                                 double p) {
    const Shape n(q, k, heads);
    const bool drop = p > 0;
    // The weights are kept for backward only when there is one (not for the target network).
    const bool keep = q.requires_grad() || k.requires_grad() || v.requires_grad();
    const DropoutMask mask(drop ? dropout_seed() : 0, p);
    const auto kt = n.columns(k), vt = n.columns(v);
    const auto options = q.options().requires_grad(false);
    const auto rows = keep ? std::vector<std::int64_t>{heads, n.S, n.L} : std::vector<std::int64_t>{n.L};
    auto weights = torch::empty(rows, options), dropped = drop ? torch::empty(rows, options) : weights;
    auto out = torch::empty({n.S, n.E}, options);
    float* o = out.data_ptr<float>();
    const float* qp = q.data_ptr<float>();
    // With one dimension per head the scores of row i are q_i k_j, whose largest is q_i times the
    // largest or the smallest k_j (rounding is monotonic): exactly the scanned maximum.
    std::vector<float> k_range(2 * static_cast<std::size_t>(heads));
    if (n.D == 1)
      for (std::int64_t h = 0; h < heads; ++h) {
        const auto [low, high] = std::minmax_element(kt.data() + h * n.L, kt.data() + (h + 1) * n.L);
        k_range[2 * h] = *low, k_range[2 * h + 1] = *high;
      }
    for (std::int64_t h = 0; h < heads; ++h)
      for (std::int64_t i = 0; i < n.S; ++i) {
        const std::int64_t row = (h * n.S + i) * n.L;
        float* pw = weights.data_ptr<float>() + (keep ? row : 0);
        float* pa = dropped.data_ptr<float>() + (keep ? row : 0);
        // Scores and their exp in one pass (with one dimension per head, q_i k_j as 0 + q_i k_j).
        float qc = 1.0f;
        const float* scores = pw;
        float top;
        if (n.D == 1) {
          qc = qp[i * q.stride(0) + h] / n.root, scores = kt.data() + h * n.L;
          top = head_max(qc, k_range[2 * h], k_range[2 * h + 1]);
        } else {
          std::fill(pw, pw + n.L, 0.0f);
          for (std::int64_t c = h * n.D; c < (h + 1) * n.D; ++c) {
            const float qd = qp[i * q.stride(0) + c] / n.root;  // as LibTorch's q / sqrt(D)
            const float* kc = kt.data() + c * n.L;
            for (std::int64_t j = 0; j < n.L; ++j) pw[j] += qd * kc[j];
          }
          top = max8(pw, n.L);
        }
        const float inverse = 1.0f / sum8_wide(n.L, [&](auto f, std::int64_t j) {
          using F = decltype(f);
          const F e = exp_nonpositive(qc * load<F>(scores + j) - top);
          store(pw + j, e);
          return e;
        });
        // Normalize and drop out; with one dimension per head, weigh the values in the same pass.
        const float* vc = vt.data() + h * n.D * n.L;
        const float one_head = sum8_wide(n.L, [&](auto f, std::int64_t j) {
          using F = decltype(f);
          const F w = load<F>(pw + j) * inverse;
          store(pw + j, w);
          const F a = drop ? mask.value(w, row + j) : w;
          if (drop) store(pa + j, a);
          return n.D == 1 ? a * load<F>(vc + j) : F{};
        });
        if (n.D == 1) o[i * n.E + h] = one_head;
        else
          for (std::int64_t c = 0; c < n.D; ++c) o[i * n.E + h * n.D + c] = dot8(pa, vc + c * n.L, n.L);
      }
    if (keep) ctx->save_for_backward({q, k, v, weights, dropped});
    ctx->saved_data["heads"] = heads;
    ctx->saved_data["scale"] = static_cast<double>(mask.scale);
    return out;
  }

  // With A = M * P (M: the mask values), O_i = sum_j A_ij v_j and P = softmax(S):
  //   dv_j = sum_i A_ij dO_i,  dP_ij = M_ij (dO_i . v_j),  dS_ij = P_ij (dP_ij - sum_l P_il dP_il),
  //   dq_i = sum_j dS_ij k_j / sqrt(D),  dk_j = sum_i dS_ij q_i / sqrt(D).
  RLE_WIDE_CLONES static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx,
                                                                 torch::autograd::tensor_list grads) {
    const auto saved = ctx->get_saved_variables();
    const auto &q = saved[0], &k = saved[1], &v = saved[2], &weights = saved[3], &dropped = saved[4];
    const Shape n(q, k, ctx->saved_data["heads"].toInt());
    const bool drop = !weights.is_same(dropped);
    const auto scale = static_cast<float>(ctx->saved_data["scale"].toDouble());
    const auto d_out = grads[0].contiguous();
    const auto kt = n.columns(k), vt = n.columns(v);
    std::vector<float> dkt(kt.size()), dvt(vt.size()), d_score(static_cast<std::size_t>(n.L));
    auto dq = torch::empty({n.S, n.E}, q.options().requires_grad(false));
    const float *go = d_out.data_ptr<float>(), *w = weights.data_ptr<float>(), *a = dropped.data_ptr<float>();
    const float* qp = q.data_ptr<float>();
    float* gq = dq.data_ptr<float>();
    for (std::int64_t h = 0; h < n.H; ++h)
      for (std::int64_t i = 0; i < n.S; ++i) {
        const float *pw = w + (h * n.S + i) * n.L, *pa = a + (h * n.S + i) * n.L;
        float* ds = d_score.data();
        for (std::int64_t c = h * n.D; c < (h + 1) * n.D; ++c) {
          const float g = go[i * n.E + c];
          const float* vc = vt.data() + c * n.L;
          float* gv = dvt.data() + c * n.L;
          const bool first = c == h * n.D;
          for_wide(n.L, [&](auto f, std::int64_t j) {
            using F = decltype(f);
            store(ds + j, (first ? F{} : load<F>(ds + j)) + g * load<F>(vc + j));
            store(gv + j, load<F>(gv + j) + load<F>(pa + j) * g);
          });
        }
        // M_ij is scale where A_ij != 0; where P_ij = 0 the mask does not matter (dS_ij = 0).
        const float dot = sum8_wide(n.L, [&](auto f, std::int64_t j) {
          using F = decltype(f);
          F d = load<F>(ds + j);
          if (drop) {
            d = load<F>(pa + j) != 0.0f ? d * scale : F{};
            store(ds + j, d);
          }
          return load<F>(pw + j) * d;
        });
        if (n.D == 1) {  // dS, and its products with q and k, in one pass
          const float qc = qp[i * q.stride(0) + h] / n.root, *kc = kt.data() + h * n.L;
          float* gk = dkt.data() + h * n.L;
          gq[i * n.E + h] = sum8_wide(n.L, [&](auto f, std::int64_t j) {
                              using F = decltype(f);
                              const F score = load<F>(pw + j) * (load<F>(ds + j) - dot);
                              store(gk + j, load<F>(gk + j) + score * qc);
                              return score * load<F>(kc + j);
                            }) /
                            n.root;
          continue;
        }
        for (std::int64_t j = 0; j < n.L; ++j) ds[j] = pw[j] * (ds[j] - dot);
        for (std::int64_t c = h * n.D; c < (h + 1) * n.D; ++c) {
          const float qc = qp[i * q.stride(0) + c] / n.root;
          float* gk = dkt.data() + c * n.L;
          for (std::int64_t j = 0; j < n.L; ++j) gk[j] += ds[j] * qc;
          gq[i * n.E + c] = dot8(ds, kt.data() + c * n.L, n.L) / n.root;
        }
      }
    return {dq, n.rows(dkt), n.rows(dvt), torch::Tensor(), torch::Tensor()};
  }

 private:
  struct Shape {
    Shape(const torch::Tensor& q, const torch::Tensor& k, std::int64_t heads)
        : S(q.size(0)), L(k.size(0)), E(q.size(1)), H(heads), D(E / H),
          root(static_cast<float>(std::sqrt(static_cast<double>(D)))) {}
    // x [L, E] (row stride as given) column by column: element (j, c) at c * L + j, so that the
    // loops over keys read contiguous memory.
    std::vector<float> columns(const torch::Tensor& x) const {
      std::vector<float> out(static_cast<std::size_t>(E * L));
      const float* p = x.data_ptr<float>();
      for (std::int64_t j = 0; j < L; ++j)
        for (std::int64_t c = 0; c < E; ++c) out[c * L + j] = p[j * x.stride(0) + c];
      return out;
    }
    // The inverse of columns(), as a new [L, E] tensor.
    torch::Tensor rows(const std::vector<float>& cols) const {
      auto out = torch::empty({L, E});
      float* p = out.data_ptr<float>();
      for (std::int64_t j = 0; j < L; ++j)
        for (std::int64_t c = 0; c < E; ++c) p[j * E + c] = cols[c * L + j];
      return out;
    }
    std::int64_t S, L, E, H, D;
    float root;
  };
};

// LayerNorm(x + dropout(r)) over the last dimension (post-norm's "add & norm"), as one kernel with
// its backward pass: a transformer layer has two or three, each 5 LibTorch ops forward and as many
// backward on [B, d_model] tensors of a few hundred elements. The mask is fast_dropout's over r,
// drawn at the same point of the generator's stream; statistics in double (LibTorch: float).
class AddNorm : public torch::autograd::Function<AddNorm> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x_in,
                               const torch::Tensor& r_in, const torch::Tensor& weight, const torch::Tensor& bias,
                               double p, double eps) {
    const bool drop = p > 0;
    const DropoutMask mask(drop ? dropout_seed() : 0, p);
    const auto x = x_in.contiguous(), r = r_in.contiguous();
    const auto S = x.size(0), E = x.size(1);
    const auto options = x.options().requires_grad(false);
    auto out = torch::empty({S, E}, options), normalized = torch::empty({S, E}, options), rstd = torch::empty({S}, options);
    const float *px = x.data_ptr<float>(), *pr = r.data_ptr<float>(), *w = weight.data_ptr<float>(), *b = bias.data_ptr<float>();
    float *po = out.data_ptr<float>(), *pn = normalized.data_ptr<float>(), *ps = rstd.data_ptr<float>();
    std::vector<float> z(static_cast<std::size_t>(E));
    for (std::int64_t i = 0; i < S; ++i) {
      if (drop) mask.apply(pr + i * E, z.data(), i * E, E);
      else std::copy(pr + i * E, pr + (i + 1) * E, z.begin());
      double mean = 0, var = 0;
      for (std::int64_t j = 0; j < E; ++j) mean += z[j] = px[i * E + j] + z[j];
      mean /= static_cast<double>(E);
      for (std::int64_t j = 0; j < E; ++j) var += (z[j] - mean) * (z[j] - mean);
      const double inv = 1.0 / std::sqrt(var / static_cast<double>(E) + eps);
      ps[i] = static_cast<float>(inv);
      for (std::int64_t j = 0; j < E; ++j) {
        pn[i * E + j] = static_cast<float>((z[j] - mean) * inv);
        po[i * E + j] = pn[i * E + j] * w[j] + b[j];
      }
    }
    ctx->save_for_backward({normalized, rstd, weight});
    ctx->saved_data["p"] = p;
    ctx->saved_data["seed"] = static_cast<std::int64_t>(drop ? mask.seed : 0);
    return out;
  }

  // With n = (z - mean) rstd and y = n w + b:  dw = sum_i dy n,  db = sum_i dy,
  // dz = rstd (g - mean_j g - n mean_j(g n)) with g = dy w;  dx = dz,  dr = M dz.
  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx, torch::autograd::tensor_list grads) {
    const auto saved = ctx->get_saved_variables();
    const auto &normalized = saved[0], &rstd = saved[1], &weight = saved[2];
    const double p = ctx->saved_data["p"].toDouble();
    const DropoutMask mask(static_cast<std::uint64_t>(ctx->saved_data["seed"].toInt()), p);
    const auto dy = grads[0].contiguous();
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
      if (p > 0) mask.apply(px + i * E, pr + i * E, i * E, E);
      else std::copy(px + i * E, px + (i + 1) * E, pr + i * E);
    }
    for (std::int64_t j = 0; j < E; ++j) pw[j] = static_cast<float>(sum_w[j]), pb[j] = static_cast<float>(sum_b[j]);
    return {dx, dr, dw, db, torch::Tensor(), torch::Tensor()};
  }
};

// linear2(dropout(relu(linear1(x)))), the feed-forward block, as one autograd Function: its two
// matrix products are LibTorch's, as linear_rows calls them, its backward pass the four
// products and two sums autograd would run, without a graph node per op. The mask is
// fast_dropout's over relu's output [B, feedforward], drawn at the same point of the stream.
class FeedForward : public torch::autograd::Function<FeedForward> {
 public:
  RLE_VECTOR_CLONES static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x,
                                                 const torch::Tensor& w1, const torch::Tensor& b1,
                                                 const torch::Tensor& w2, const torch::Tensor& b2, double p) {
    const bool drop = p > 0;
    const DropoutMask mask(drop ? dropout_seed() : 0, p);
    auto hidden = rle::inference::linear_rows(x, w1, b1);  // relu(hidden) in place, then its dropout
    float* h = hidden.data_ptr<float>();
    const std::int64_t n = hidden.numel();
    for (std::int64_t e = 0; e < n; ++e) h[e] = h[e] > 0 ? h[e] : 0.0f;
    auto dropped = hidden;
    if (drop) {
      dropped = torch::empty_like(hidden);
      mask.apply(h, dropped.data_ptr<float>(), 0, n);
    }
    ctx->save_for_backward({x, w1, w2, dropped});
    ctx->saved_data["scale"] = static_cast<double>(drop ? mask.scale : 1.0f);
    return rle::inference::linear_rows(dropped, w2, b2);
  }

  // a = M relu(h): where a > 0 the unit was active and kept (gradient scale), elsewhere 0.
  RLE_VECTOR_CLONES static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx,
                                                                 torch::autograd::tensor_list grads) {
    const auto saved = ctx->get_saved_variables();
    const auto &x = saved[0], &w1 = saved[1], &w2 = saved[2], &dropped = saved[3];
    const auto scale = static_cast<float>(ctx->saved_data["scale"].toDouble());
    const auto d_out = grads[0];
    auto d_hidden = d_out.mm(w2);
    float* g = d_hidden.data_ptr<float>();
    const float* a = dropped.data_ptr<float>();
    for (std::int64_t e = 0, n = d_hidden.numel(); e < n; ++e) g[e] = a[e] > 0 ? g[e] * scale : 0.0f;
    return {d_hidden.mm(w1), d_hidden.t().mm(x), d_hidden.sum(0), d_out.t().mm(dropped), d_out.sum(0), torch::Tensor()};
  }
};

}  // namespace tqn
