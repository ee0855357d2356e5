// The paper's Transformer Q-Network (TQN): a transformer encoder-decoder as the first layer of a
// DQN. The minibatch [B, obs] is ONE sequence of length B, so attention runs across the B
// observations of the batch (at acting time B = 1):
//   memory = encoder(x);  y = decoder(x, memory);  Q = fc3(relu(fc2(relu(fc1(y)))))
// d_model is the observation size (no embedding, no positional encoding), as in the paper. The
// layers are PyTorch's nn.TransformerEncoderLayer / DecoderLayer (post-norm, ReLU, layer-norm eps
// 1e-5) written out here, with PyTorch's parameter names (encoder.layers.0.self_attn.in_proj_weight,
// ..., fc1.weight), so a PyTorch state_dict loads by name. Written out rather than LibTorch's own
// modules for speed. Dropout: LibTorch 1.13 draws masks element by element from its generator
// (about 12 of the 18 ms of a training step here); this draws one seed per mask from the same
// generator and expands it with a counter-based hash, so runs stay reproducible and resumable
// through the engine's checkpoint of that generator. Attention: over a minibatch of 128 with
// head size 1 it is many small ops on [heads, 128, 128] tensors, so it is one hand-written
// kernel with its backward pass, and so are each add & norm and the feed-forward block (`fused`;
// the op-by-op form stays as the reference).
#include <torch/nn/functional/linear.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/init.h>
#include <torch/csrc/autograd/custom_function.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <vector>

#include "rle/inference.hpp"
#include "rle/network.hpp"

namespace {

namespace F = torch::nn::functional;

// The dropout masks: one seed per mask from LibTorch's generator (so runs stay reproducible and
// resumable through the engine's checkpoint of it), expanded with a counter-based hash.
std::uint64_t dropout_seed() {
  return static_cast<std::uint64_t>(
      torch::randint(std::numeric_limits<std::int64_t>::max(), {1}, torch::kInt64).item<std::int64_t>());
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

  static std::uint32_t mix(std::uint32_t x) {
    x ^= x >> 16;
    x *= 0x7feb352dU;
    x ^= x >> 15;
    x *= 0x846ca68bU;
    return x ^ (x >> 16);
  }
  bool kept(std::int64_t e) const { return mix((static_cast<std::uint32_t>(e) ^ lo) * hi) < keep; }

  // out[j] = x[j] * (mask value of element first + j: scale or 0), for j in [0, n).
  void apply(const float* x, float* out, std::int64_t first, std::int64_t n) const {
    for (std::int64_t j = 0; j < n; ++j) out[j] = kept(first + j) ? x[j] * scale : 0.0f;
  }
};

// The dropout and attention kernels are compiled twice, for AVX2 and for the x86-64 baseline, and the loader
// picks one by CPU. Both give the same numbers: there is no FMA contraction (-ffp-contract=off) and
// every reduction has the same 8-way order whatever the vector width.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define RLE_VECTOR_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define RLE_VECTOR_CLONES
#endif

// Inverted dropout with DropoutMask.
RLE_VECTOR_CLONES torch::Tensor fast_dropout(const torch::Tensor& x, double p, bool training) {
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
inline float exp_nonpositive(float x) {
  const float c = x < -87.0f ? -87.0f : x;
  const float n = (c * 1.44269504088896341f + 12582912.0f) - 12582912.0f;  // round to nearest
  float r = c - n * 0.693359375f;
  r = r + n * 2.12194440e-4f;
  float y = 1.9875691500e-4f;
  y = y * r + 1.3981999507e-3f;
  y = y * r + 8.3334519073e-3f;
  y = y * r + 4.1665795894e-2f;
  y = y * r + 1.6666665459e-1f;
  y = y * r + 5.0000001201e-1f;
  y = y * r * r + r + 1.0f;
  const float two_n = std::bit_cast<float>((static_cast<std::int32_t>(n) + 127) << 23);
  return x > -87.0f ? y * two_n : 0.0f;
}

// sum_j term(j) for j in [0, n) with 8 interleaved partial sums: a loop the compiler vectorizes
// without -ffast-math, in a fixed order (so deterministic).
template <class Term>
inline float sum8(std::int64_t n, Term term) {
  float acc[8] = {};
  std::int64_t j = 0;
  for (; j + 8 <= n; j += 8)
    for (int l = 0; l < 8; ++l) acc[l] += term(j + l);
  for (; j < n; ++j) acc[0] += term(j);
  return ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
}

inline float dot8(const float* a, const float* b, std::int64_t n) {
  return sum8(n, [&](std::int64_t j) { return a[j] * b[j]; });
}

inline float head_max(float q, float k_low, float k_high) { return q >= 0 ? q * k_high : q * k_low; }

inline float max8(const float* a, std::int64_t n) {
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
  RLE_VECTOR_CLONES static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& q, const torch::Tensor& k,
                               const torch::Tensor& v, std::int64_t heads, double p) {
    const Shape n(q, k, heads);
    const bool drop = p > 0;
    const DropoutMask mask(drop ? dropout_seed() : 0, p);
    const auto kt = n.columns(k), vt = n.columns(v);
    const auto options = q.options().requires_grad(false);
    auto weights = torch::empty({heads, n.S, n.L}, options), dropped = drop ? torch::empty({heads, n.S, n.L}, options) : weights;
    auto out = torch::empty({n.S, n.E}, options);
    float *w = weights.data_ptr<float>(), *a = dropped.data_ptr<float>(), *o = out.data_ptr<float>();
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
        float* pw = w + (h * n.S + i) * n.L;
        if (n.D == 1) {  // scores and their exp in one pass (q_i k_j, as 0 + q_i k_j)
          const float qc = qp[i * q.stride(0) + h] / n.root, *kc = kt.data() + h * n.L;
          const float top = head_max(qc, k_range[2 * h], k_range[2 * h + 1]);
          for (std::int64_t j = 0; j < n.L; ++j) pw[j] = exp_nonpositive(qc * kc[j] - top);
        } else {
          std::fill(pw, pw + n.L, 0.0f);
          for (std::int64_t c = h * n.D; c < (h + 1) * n.D; ++c) {
            const float qc = qp[i * q.stride(0) + c] / n.root;  // as LibTorch's q / sqrt(D)
            const float* kc = kt.data() + c * n.L;
            for (std::int64_t j = 0; j < n.L; ++j) pw[j] += qc * kc[j];
          }
          const float top = max8(pw, n.L);
          for (std::int64_t j = 0; j < n.L; ++j) pw[j] = exp_nonpositive(pw[j] - top);
        }
        const float sum = sum8(n.L, [&](std::int64_t j) { return pw[j]; });
        const float inverse = 1.0f / sum;
        for (std::int64_t j = 0; j < n.L; ++j) pw[j] *= inverse;
        float* pa = a + (h * n.S + i) * n.L;
        if (drop) mask.apply(pw, pa, (h * n.S + i) * n.L, n.L);
        for (std::int64_t c = h * n.D; c < (h + 1) * n.D; ++c) o[i * n.E + c] = dot8(pa, vt.data() + c * n.L, n.L);
      }
    ctx->save_for_backward({q, k, v, weights, dropped});
    ctx->saved_data["heads"] = heads;
    ctx->saved_data["scale"] = static_cast<double>(mask.scale);
    return out;
  }

  // With A = M * P (M: the mask values), O_i = sum_j A_ij v_j and P = softmax(S):
  //   dv_j = sum_i A_ij dO_i,  dP_ij = M_ij (dO_i . v_j),  dS_ij = P_ij (dP_ij - sum_l P_il dP_il),
  //   dq_i = sum_j dS_ij k_j / sqrt(D),  dk_j = sum_i dS_ij q_i / sqrt(D).
  RLE_VECTOR_CLONES static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx,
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
        std::fill(d_score.begin(), d_score.end(), 0.0f);
        for (std::int64_t c = h * n.D; c < (h + 1) * n.D; ++c) {
          const float g = go[i * n.E + c];
          const float* vc = vt.data() + c * n.L;
          float* gv = dvt.data() + c * n.L;
          for (std::int64_t j = 0; j < n.L; ++j) {
            d_score[j] += g * vc[j];
            gv[j] += pa[j] * g;
          }
        }
        // M_ij is scale where A_ij != 0; where P_ij = 0 the mask does not matter (dS_ij = 0).
        if (drop)
          for (std::int64_t j = 0; j < n.L; ++j) d_score[j] = pa[j] != 0 ? d_score[j] * scale : 0.0f;
        const float dot = dot8(pw, d_score.data(), n.L);
        for (std::int64_t j = 0; j < n.L; ++j) d_score[j] = pw[j] * (d_score[j] - dot);
        for (std::int64_t c = h * n.D; c < (h + 1) * n.D; ++c) {
          const float qc = qp[i * q.stride(0) + c] / n.root;
          float* gk = dkt.data() + c * n.L;
          for (std::int64_t j = 0; j < n.L; ++j) gk[j] += d_score[j] * qc;
          gq[i * n.E + c] = dot8(d_score.data(), kt.data() + c * n.L, n.L) / n.root;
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
// matrix products are LibTorch's addmm as F::linear calls them, its backward pass the four
// products and two sums autograd would run, without a graph node per op. The mask is
// fast_dropout's over relu's output [B, feedforward], drawn at the same point of the stream.
class FeedForward : public torch::autograd::Function<FeedForward> {
 public:
  RLE_VECTOR_CLONES static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x,
                                                 const torch::Tensor& w1, const torch::Tensor& b1,
                                                 const torch::Tensor& w2, const torch::Tensor& b2, double p) {
    const bool drop = p > 0;
    const DropoutMask mask(drop ? dropout_seed() : 0, p);
    auto hidden = torch::addmm(b1, x, w1.t());  // relu(hidden) in place, then its dropout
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
    return torch::addmm(b2, dropped, w2.t());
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

// nn.MultiheadAttention for one sequence [S, E], packed in_proj as in PyTorch.
class AttentionImpl : public torch::nn::Module {
 public:
  AttentionImpl(std::int64_t embed, std::int64_t heads, double dropout_p, bool fused)
      : embed_(embed), heads_(heads), p_(dropout_p), fused_(fused) {
    in_proj_weight = register_parameter("in_proj_weight", torch::empty({3 * embed, embed}));
    in_proj_bias = register_parameter("in_proj_bias", torch::zeros({3 * embed}));
    out_proj = register_module("out_proj", torch::nn::Linear(embed, embed));
    torch::nn::init::xavier_uniform_(in_proj_weight);
    torch::nn::init::zeros_(out_proj->bias);
  }

  torch::Tensor forward(const torch::Tensor& query, const torch::Tensor& memory, bool self) {
    const auto S = query.size(0), L = memory.size(0), D = embed_ / heads_;
    torch::Tensor q, k, v;
    if (self) {
      auto qkv = F::linear(query, in_proj_weight, in_proj_bias).chunk(3, -1);
      q = qkv[0], k = qkv[1], v = qkv[2];
    } else {
      q = F::linear(query, in_proj_weight.narrow(0, 0, embed_), in_proj_bias.narrow(0, 0, embed_));
      auto kv = F::linear(memory, in_proj_weight.narrow(0, embed_, 2 * embed_), in_proj_bias.narrow(0, embed_, 2 * embed_))
                    .chunk(2, -1);
      k = kv[0], v = kv[1];
    }
    if (fused_) return out_proj->forward(Attend::apply(q, k, v, heads_, is_training() ? p_ : 0.0));
    q = q.reshape({S, heads_, D}).transpose(0, 1) / std::sqrt(static_cast<double>(D));
    k = k.reshape({L, heads_, D}).transpose(0, 1);
    v = v.reshape({L, heads_, D}).transpose(0, 1);
    auto weights = fast_dropout(torch::softmax(torch::bmm(q, k.transpose(1, 2)), -1), p_, is_training());
    return out_proj->forward(torch::bmm(weights, v).transpose(0, 1).reshape({S, embed_}));
  }

  // Attention over a single key: the softmax weight is exactly 1, so the output is
  // out_proj(v_proj(key)) whatever the query.
  std::vector<double> single_key(const std::vector<double>& key) {
    std::vector<double> v, out;
    rle::inference::linear(in_proj_weight, in_proj_bias, key, v, 2 * embed_, embed_);
    rle::inference::linear(out_proj->weight, out_proj->bias, v, out);
    return out;
  }

  torch::Tensor in_proj_weight, in_proj_bias;
  torch::nn::Linear out_proj{nullptr};

 private:
  std::int64_t embed_, heads_;
  double p_;
  bool fused_;
};
TORCH_MODULE(Attention);

struct LayerOptions {
  std::int64_t d_model, heads, feedforward;
  double dropout;
  bool fused;
};

// nn.TransformerEncoderLayer (post-norm) and nn.TransformerDecoderLayer, PyTorch's names.
class LayerImpl : public torch::nn::Module {
 public:
  LayerImpl(const LayerOptions& o, bool decoder) : p_(o.dropout), fused_(o.fused) {
    self_attn = register_module("self_attn", Attention(o.d_model, o.heads, o.dropout, o.fused));
    if (decoder) multihead_attn = register_module("multihead_attn", Attention(o.d_model, o.heads, o.dropout, o.fused));
    linear1 = register_module("linear1", torch::nn::Linear(o.d_model, o.feedforward));
    linear2 = register_module("linear2", torch::nn::Linear(o.feedforward, o.d_model));
    const auto norm = torch::nn::LayerNormOptions({o.d_model}).eps(1e-5);
    norm1 = register_module("norm1", torch::nn::LayerNorm(norm));
    norm2 = register_module("norm2", torch::nn::LayerNorm(norm));
    if (decoder) norm3 = register_module("norm3", torch::nn::LayerNorm(norm));
  }

  torch::Tensor forward(torch::Tensor x, const torch::Tensor& memory) {
    const bool training = is_training();
    // norm(x + dropout(r))
    auto add_norm = [&](const torch::Tensor& r, torch::nn::LayerNorm& norm) {
      return fused_ ? AddNorm::apply(x, r, norm->weight, norm->bias, training ? p_ : 0.0, 1e-5)
                    : norm->forward(x + fast_dropout(r, p_, training));
    };
    x = add_norm(self_attn->forward(x, x, true), norm1);
    auto* last = &norm2;
    if (multihead_attn) {
      x = add_norm(multihead_attn->forward(x, memory, false), norm2);
      last = &norm3;
    }
    const auto ff = fused_ ? FeedForward::apply(x, linear1->weight, linear1->bias, linear2->weight, linear2->bias,
                                                training ? p_ : 0.0)
                           : linear2->forward(fast_dropout(torch::relu(linear1->forward(x)), p_, training));
    return add_norm(ff, *last);
  }

  // forward() for a sequence of one token, in eval mode.
  std::vector<double> act(std::vector<double> x, const std::vector<double>& memory) {
    using namespace rle::inference;
    auto add_norm = [&](const std::vector<double>& residual, torch::nn::LayerNorm& norm) {
      for (std::size_t i = 0; i < x.size(); ++i) x[i] += residual[i];
      layer_norm(x, norm->weight, norm->bias, 1e-5);
    };
    add_norm(self_attn->single_key(x), norm1);
    auto* last = &norm2;
    if (multihead_attn) {
      add_norm(multihead_attn->single_key(memory), norm2);
      last = &norm3;
    }
    std::vector<double> hidden, ff;
    linear(linear1->weight, linear1->bias, x, hidden);
    relu(hidden);
    linear(linear2->weight, linear2->bias, hidden, ff);
    add_norm(ff, *last);
    return x;
  }

  Attention self_attn{nullptr}, multihead_attn{nullptr};
  torch::nn::Linear linear1{nullptr}, linear2{nullptr};
  torch::nn::LayerNorm norm1{nullptr}, norm2{nullptr}, norm3{nullptr};

 private:
  double p_;
  bool fused_;
};
TORCH_MODULE(Layer);

// nn.TransformerEncoder / nn.TransformerDecoder: `layers` deep copies of one layer (PyTorch's
// _get_clones), no final norm.
class StackImpl : public torch::nn::Module {
 public:
  StackImpl(const LayerOptions& o, bool decoder, std::int64_t count) {
    layers = register_module("layers", torch::nn::ModuleList());
    Layer first(o, decoder);
    for (std::int64_t i = 0; i < count; ++i) {
      Layer layer(o, decoder);
      torch::NoGradGuard no_grad;
      auto src = first->parameters(), dst = layer->parameters();
      for (std::size_t j = 0; j < src.size(); ++j) dst[j].copy_(src[j]);
      layers->push_back(layer);
    }
  }
  torch::Tensor forward(torch::Tensor x, const torch::Tensor& memory) {
    for (const auto& layer : *layers) x = layer->as<LayerImpl>()->forward(x, memory.defined() ? memory : x);
    return x;
  }
  std::vector<double> act(std::vector<double> x, const std::vector<double>& memory) {
    for (const auto& layer : *layers) x = layer->as<LayerImpl>()->act(x, memory);
    return x;
  }
  torch::nn::ModuleList layers{nullptr};
};
TORCH_MODULE(Stack);

class Tqn final : public rle::QNetwork {
 public:
  static rle::Keys keys() {
    return {
        rle::Key("encoder_layers", std::int64_t{2}, "transformer encoder layers").min(1),
        rle::Key("decoder_layers", std::int64_t{2}, "transformer decoder layers").min(1),
        rle::Key("heads", std::int64_t{0}, "attention heads; 0: the observation size (the paper); must divide it").min(0),
        rle::Key("dim_feedforward", std::int64_t{256}, "width of each transformer layer's feed-forward block").min(1),
        rle::Key("dropout", 0.1, "dropout inside the transformer layers").min(0).max(1),
        rle::Key("hidden_sizes", rle::IntList{128, 256}, "widths of the ReLU head after the decoder").min(1),
        rle::Key("fused", true,
                 "attention, each dropout + residual + layer norm, and the feed-forward blocks as hand-written "
                 "kernels with their backward passes rather than LibTorch's ops: the same function, equal up to "
                 "float rounding, faster"),
    };
  }

  Tqn(const rle::ConfigView& config, const rle::NetworkContext& context) {
    const std::int64_t d_model = context.observation_size;
    const std::int64_t heads = config.get_int("heads") == 0 ? d_model : config.get_int("heads");
    if (d_model % heads != 0)
      throw rle::ConfigError("network.heads", "network.heads = " + std::to_string(heads) +
                                                  " must divide the observation size " + std::to_string(d_model));
    const LayerOptions layer{d_model, heads, config.get_int("dim_feedforward"), config.get_double("dropout"),
                             config.get_bool("fused")};
    dropout_ = layer.dropout;
    encoder_ = register_module("encoder", Stack(layer, false, config.get_int("encoder_layers")));
    decoder_ = register_module("decoder", Stack(layer, true, config.get_int("decoder_layers")));
    std::int64_t in = d_model;
    for (std::int64_t width : config.get_ints("hidden_sizes")) {
      head_.push_back(register_module("fc" + std::to_string(head_.size() + 1), torch::nn::Linear(in, width)));
      in = width;
    }
    head_.push_back(register_module("fc" + std::to_string(head_.size() + 1), torch::nn::Linear(in, context.n_actions)));
  }

  // Acting: a sequence of one token, where every attention has a single key. Valid when no
  // dropout is active.
  bool act(std::span<const float> observation, std::span<float> q_values) override {
    if (is_training() && dropout_ > 0) return false;
    const std::vector<double> x(observation.begin(), observation.end());
    rle::inference::relu_stack(head_, decoder_->act(x, encoder_->act(x, {})), q_values);
    return true;
  }

  // [B, obs] is one sequence of B tokens.
  torch::Tensor forward(torch::Tensor x) override {
    auto memory = encoder_->forward(x, {});
    auto y = decoder_->forward(x, memory);
    for (std::size_t i = 0; i + 1 < head_.size(); ++i) y = torch::relu(head_[i]->forward(y));
    return head_.back()->forward(y);
  }

 private:
  Stack encoder_{nullptr}, decoder_{nullptr};
  std::vector<torch::nn::Linear> head_;
  double dropout_ = 0;
};

}  // namespace

RLE_PLUGIN("tqn", "1.4.0",
           rle::network<Tqn>("tqn", "1.4.0",
                             "the paper's Transformer Q-Network: encoder-decoder over the minibatch, then a ReLU head"))
