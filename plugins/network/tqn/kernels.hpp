// The TQN's fused path: hand-written kernels, each with its backward pass, for what a TQN training
// step spends most of its time on as LibTorch ops (many small ops on [B, d_model] tensors, and
// the [heads, B, B] attention weights): dropout masks, the attention over the minibatch, add &
// norm, the feed-forward block, and a whole layer over them as one autograd Function. Each equals
// the op-by-op form in tqn.cpp up to float rounding (tests/unit/test_networks.cpp) and draws from
// LibTorch's generator at the same points. The kernels themselves are in level_kernels.hpp,
// compiled once per CPU level; this file declares what they share and the layer around them.
#pragma once

#include <ATen/core/LegacyTypeDispatch.h>
#include <torch/csrc/autograd/custom_function.h>
#include <torch/types.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <type_traits>
#include <vector>

#include "dropout.hpp"
#include "rle/kernels/inference.hpp"

namespace tqn {

// An attention block's parameters (PyTorch's names: self_attn or multihead_attn, and its norm).
struct AttentionParams {
  torch::Tensor in_proj_weight, in_proj_bias, out_proj_weight, out_proj_bias, norm_weight, norm_bias;
};
// The feed-forward block's: linear1, linear2 and the layer's last norm.
struct FeedForwardParams {
  torch::Tensor linear1_weight, linear1_bias, linear2_weight, linear2_bias, norm_weight, norm_bias;
};
// A layer's: the self-attention, for a decoder layer the cross-attention, and the feed-forward
// block. Autograd takes parameters as one flat list: flat() and the constructor from one are
// the only two places that know its order.
struct LayerParams {
  std::vector<AttentionParams> attentions;
  FeedForwardParams feed_forward;

  LayerParams() = default;
  explicit LayerParams(torch::TensorList flat) {
    auto at = [&](std::size_t i) { return flat[i]; };
    const std::size_t blocks = flat.size() / 6;
    for (std::size_t a = 0; a + 1 < blocks; ++a) {
      const std::size_t b = 6 * a;
      attentions.push_back({at(b), at(b + 1), at(b + 2), at(b + 3), at(b + 4), at(b + 5)});
    }
    const std::size_t f = 6 * (blocks - 1);
    feed_forward = {at(f), at(f + 1), at(f + 2), at(f + 3), at(f + 4), at(f + 5)};
  }
  std::vector<torch::Tensor> flat() const {
    std::vector<torch::Tensor> out;
    for (const auto& a : attentions)
      out.insert(out.end(),
                 {a.in_proj_weight, a.in_proj_bias, a.out_proj_weight, a.out_proj_bias, a.norm_weight, a.norm_bias});
    const auto& f = feed_forward;
    out.insert(out.end(),
               {f.linear1_weight, f.linear1_bias, f.linear2_weight, f.linear2_bias, f.norm_weight, f.norm_bias});
    return out;
  }
};

// What each kernel's forward keeps for its backward pass.
struct AttendTape {  // the signed numerators e [H, S, L] and the rows' 1 / sum [H, S]
  torch::Tensor numerators, inverses;
  DropoutMask mask;
};
struct NormTape {  // the normalized rows and their 1 / std
  torch::Tensor normalized, rstd;
  DropoutMask mask;
};
struct AttentionTape {
  torch::Tensor x, memory, projected, kv, attended;  // memory and kv: the cross-attention's
  AttendTape attend;
  NormTape norm;
};
struct FeedForwardTape {
  torch::Tensor x, dropped;  // relu's output after dropout
  DropoutMask mask;
  NormTape norm;
};
struct LayerTape : torch::CustomClassHolder {
  std::vector<AttentionTape> attentions;
  FeedForwardTape feed_forward;
};

struct AddNormGrads {
  torch::Tensor dx, dr, dw, db;  // to the residual, to the block, to the norm's weight and bias
};
struct FeedForwardGrads {
  torch::Tensor dx, dw1, db1, dw2, db2;
};

enum class Layout { columns, rows };

// One CPU level's kernels (level_kernels.hpp says what each computes). Masks are passed by value:
// a kernel's own copy, which the compiler knows none of its stores can change.
struct Kernels {
  void (*mask_values)(DropoutMask mask, std::int64_t first, std::int64_t n, float* out);
  torch::Tensor (*attend)(const torch::Tensor& qt, const torch::Tensor& kt, const torch::Tensor& vt, std::int64_t heads,
                          DropoutMask mask, AttendTape* tape);
  void (*attend_backward)(const torch::Tensor& d_out, const torch::Tensor& qt, const torch::Tensor& kt,
                          const torch::Tensor& vt, std::int64_t heads, const AttendTape& tape, const torch::Tensor& dqt,
                          const torch::Tensor& dkt, const torch::Tensor& dvt);
  torch::Tensor (*add_norm)(const torch::Tensor& x, const torch::Tensor& r, const torch::Tensor& weight,
                            const torch::Tensor& bias, DropoutMask mask, double eps, NormTape* tape);
  AddNormGrads (*add_norm_backward)(const torch::Tensor& dy, const torch::Tensor& weight, const NormTape& tape);
  torch::Tensor (*feed_forward)(const torch::Tensor& x, const FeedForwardParams& w, DropoutMask mask,
                                torch::Tensor* dropped);
  FeedForwardGrads (*feed_forward_backward)(const torch::Tensor& dy, const torch::Tensor& x, const FeedForwardParams& w,
                                            DropoutMask mask, const torch::Tensor& dropped);
  void (*linear_backward_columns)(const float* dyt, std::int64_t N, std::int64_t S, const torch::Tensor& x,
                                  const torch::Tensor& w, float* dw, float* db, float* dx);
  torch::Tensor (*linear_small)(const torch::Tensor& x, const float* w, const float* b, std::int64_t N, Layout layout);
};

}  // namespace tqn

#define RLE_KERNELS_FILE "network/tqn/level_kernels.hpp"
#include "rle/kernels/each_level.hpp"

namespace tqn {

// This CPU's kernels.
inline const Kernels& kernels() { return RLE_SIMD_PICK(tqn, kernels); }

// Inverted dropout with DropoutMask, for the op-by-op form: x times the mask's values.
inline torch::Tensor fast_dropout(const torch::Tensor& x, double p, bool training) {
  if (!training || p == 0) return x;
  if (p >= 1) return torch::zeros_like(x);
  auto mask = torch::empty(x.sizes(), x.options().requires_grad(false));
  kernels().mask_values(DropoutMask::draw(p), 0, mask.numel(), mask.data_ptr<float>());
  return x * mask;
}

// One post-norm transformer layer, PyTorch's nn.TransformerEncoderLayer (no memory) or
// nn.TransformerDecoderLayer, as one autograd Function over the kernels, so that a training
// step has one graph node per layer instead of one per op:
//   x = norm1(x + drop(self_attn(x)));  [x = norm2(x + drop(cross_attn(x, memory)));]
//   x = norm_last(x + drop(linear2(drop(relu(linear1(x))))))
// with attn(x, m) = out_proj(attend(x W_q + b_q, m W_k + b_k, m W_v + b_v)) and W = in_proj_weight.
// The projections are computed as W x^T + b, the column layout attend reads: for q^T [E, S] and
// k^T, v^T [E, L], each row one dimension of every query or key, contiguous. The masks are drawn
// in the order of the op-by-op form.
//
// attend, with P_ij = e_ij / sum_l e_il, e_ij = exp(s_ij - max_l s_il), s_ij = q_i . k_j / sqrt(D),
// and M the mask (scale or 0): O_i = sum_j M_ij P_ij v_j = scale sum_{j kept} e_ij v_j / sum_l e_il,
// each row one pass over the keys. Its backward pass needs P and M: the tape keeps e with its sign
// bit set where dropped (e >= 0, so |e| and the sign are both exact) and each row's 1 / sum, one
// [H, S, L] buffer written once. With u = |e|, c_i = 1 / sum_l u_il, P = c u and A = M P:
//   dv_j = sum_i A_ij dO_i,  dP_ij = M_ij (dO_i . v_j),  dS_ij = P_ij (dP_ij - sum_l P_il dP_il),
//   dq_i = sum_j dS_ij k_j / sqrt(D),  dk_j = sum_i dS_ij q_i / sqrt(D),
// with c_i taken out of the sums over j.
//
// The small linear maps (N, K of 4 to 24: the projections, the out-projection and their
// gradients) are kernels too: LibTorch's addmm, mm and sum cost more in dispatch and OpenBLAS's
// packing than in arithmetic at these sizes, and their rounding depends on the CPU's BLAS kernel.
class Layer : public torch::autograd::Function<Layer> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x,
                               const c10::optional<torch::Tensor>& memory, torch::TensorList params, std::int64_t heads,
                               double p) {
    auto tape = c10::make_intrusive<LayerTape>();
    at::AutoDispatchBelowADInplaceOrView below_autograd;  // autograd's bookkeeping skipped: this is the node
    auto out = run(x, memory.value_or(torch::Tensor()), LayerParams(params), heads, p, tape.get());
    ctx->save_for_backward(params.vec());
    // saved_data holds IValues; a capsule carries a C++ object that TorchScript never sees.
    ctx->saved_data["tape"] = c10::IValue::make_capsule(tape);
    ctx->saved_data["heads"] = heads;
    return out;
  }

  // The forward pass itself; without a tape (no backward pass to come), it keeps nothing.
  static torch::Tensor run(torch::Tensor x, const torch::Tensor& memory, const LayerParams& w, std::int64_t heads,
                           double p, LayerTape* tape) {
    const auto& k = kernels();
    const std::int64_t E = x.size(1);
    if (tape) tape->attentions.resize(w.attentions.size());
    for (std::size_t a = 0; a < w.attentions.size(); ++a) {
      const auto& in = w.attentions[a];
      AttentionTape* t = tape ? &tape->attentions[a] : nullptr;
      torch::Tensor q, keys, values, projected, kv;
      const float *pw = in.in_proj_weight.data_ptr<float>(), *pb = in.in_proj_bias.data_ptr<float>();
      if (a == 0) {
        projected = k.linear_small(x, pw, pb, 3 * E, Layout::columns);
        q = projected.narrow(0, 0, E), keys = projected.narrow(0, E, E), values = projected.narrow(0, 2 * E, E);
      } else {
        projected = q = k.linear_small(x, pw, pb, E, Layout::columns);
        kv = k.linear_small(memory, pw + E * E, pb + E, 2 * E, Layout::columns);
        keys = kv.narrow(0, 0, E), values = kv.narrow(0, E, E);
      }
      const auto attended = k.attend(q, keys, values, heads, DropoutMask::draw(p), t ? &t->attend : nullptr);
      const auto r = k.linear_small(attended, in.out_proj_weight.data_ptr<float>(), in.out_proj_bias.data_ptr<float>(),
                                    E, Layout::rows);
      if (t)
        t->x = x, t->memory = a == 0 ? torch::Tensor() : memory, t->projected = projected, t->kv = kv,
        t->attended = attended;
      x = k.add_norm(x, r, in.norm_weight, in.norm_bias, DropoutMask::draw(p), 1e-5, t ? &t->norm : nullptr);
    }
    const auto& ff = w.feed_forward;
    FeedForwardTape* t = tape ? &tape->feed_forward : nullptr;
    const auto mask = DropoutMask::draw(p);
    const auto r = k.feed_forward(x, ff, mask, t ? &t->dropped : nullptr);
    if (t) t->x = x, t->mask = mask;
    return k.add_norm(x, r, ff.norm_weight, ff.norm_bias, DropoutMask::draw(p), 1e-5, t ? &t->norm : nullptr);
  }

  // Each block's backward in reverse: the norm's (dx to the residual, dr to the block), then the
  // block's. A block's input gets the sum of both.
  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx,
                                               torch::autograd::tensor_list grads) {
    const LayerParams w(ctx->get_saved_variables());
    at::AutoDispatchBelowADInplaceOrView below_autograd;
    const auto holder = ctx->saved_data["tape"].toCapsule();
    const auto* tape = static_cast<const LayerTape*>(holder.get());
    const auto heads = ctx->saved_data["heads"].toInt();
    const auto& k = kernels();
    LayerParams dw;
    dw.attentions.resize(w.attentions.size());
    torch::Tensor d_memory;

    const auto& ff = tape->feed_forward;
    const auto norm = k.add_norm_backward(grads[0], w.feed_forward.norm_weight, ff.norm);
    const auto d_ff = k.feed_forward_backward(norm.dr, ff.x, w.feed_forward, ff.mask, ff.dropped);
    torch::Tensor dx = norm.dx;
    dx.add_(d_ff.dx);
    dw.feed_forward = {d_ff.dw1, d_ff.db1, d_ff.dw2, d_ff.db2, norm.dw, norm.db};

    for (std::size_t a = w.attentions.size(); a-- > 0;) {
      const auto& t = tape->attentions[a];
      const auto& in = w.attentions[a];
      auto& d = dw.attentions[a];
      const auto block_norm = k.add_norm_backward(dx, in.norm_weight, t.norm);
      d.norm_weight = block_norm.dw, d.norm_bias = block_norm.db;
      const auto S = t.x.size(0), E = t.x.size(1);
      const auto options = t.x.options().requires_grad(false);
      // The out-projection's, then the attention's, then the projections' gradients.
      auto d_attended = torch::zeros({S, E}, options);
      d.out_proj_weight = torch::empty({E, E}, options), d.out_proj_bias = torch::empty({E}, options);
      k.linear_backward_columns(rle::inference::transposed(block_norm.dr).data(), E, S, t.attended, in.out_proj_weight,
                                d.out_proj_weight.data_ptr<float>(), d.out_proj_bias.data_ptr<float>(),
                                d_attended.data_ptr<float>());
      // dL/d(W x^T + b) in its column layout, for q, k and v.
      auto d_projected = torch::zeros({(a == 0 ? 3 : 1) * E, S}, options);
      auto d_kv = a == 0 ? d_projected.narrow(0, E, 2 * E) : torch::zeros({2 * E, t.memory.size(0)}, options);
      auto dq = d_projected.narrow(0, 0, E), dk = d_kv.narrow(0, 0, E), dv = d_kv.narrow(0, E, E);
      d.in_proj_weight = torch::empty({3 * E, E}, options), d.in_proj_bias = torch::empty({3 * E}, options);
      float *pw = d.in_proj_weight.data_ptr<float>(), *pb = d.in_proj_bias.data_ptr<float>();
      dx = block_norm.dx;  // the residual's gradient, to which the projections' is added
      if (a == 0) {
        k.attend_backward(d_attended, t.projected.narrow(0, 0, E), t.projected.narrow(0, E, E),
                          t.projected.narrow(0, 2 * E, E), heads, t.attend, dq, dk, dv);
        k.linear_backward_columns(d_projected.data_ptr<float>(), 3 * E, S, t.x, in.in_proj_weight, pw, pb,
                                  dx.data_ptr<float>());
      } else {
        k.attend_backward(d_attended, t.projected, t.kv.narrow(0, 0, E), t.kv.narrow(0, E, E), heads, t.attend, dq, dk,
                          dv);
        k.linear_backward_columns(dq.data_ptr<float>(), E, S, t.x, in.in_proj_weight.narrow(0, 0, E), pw, pb,
                                  dx.data_ptr<float>());
        d_memory = torch::zeros({t.memory.size(0), E}, options);
        k.linear_backward_columns(d_kv.data_ptr<float>(), 2 * E, t.memory.size(0), t.memory,
                                  in.in_proj_weight.narrow(0, E, 2 * E), pw + E * E, pb + E,
                                  d_memory.data_ptr<float>());
      }
    }
    torch::autograd::tensor_list out{dx, d_memory};
    const auto flat = dw.flat();
    out.insert(out.end(), flat.begin(), flat.end());
    out.emplace_back();  // heads
    out.emplace_back();  // p
    return out;
  }
};

}  // namespace tqn
