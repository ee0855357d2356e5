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
#include <memory>
#include <type_traits>
#include <vector>

#include "dropout.hpp"
#include "rle/kernels/inference.hpp"

namespace tqn {

// An attention block's parameters (PyTorch's names: self_attn or multihead_attn, and its norm).
struct AttentionParams {
  torch::Tensor in_proj_weight, in_proj_bias, out_proj_weight, out_proj_bias, norm_weight, norm_bias;
  // The order of autograd's flat parameter list (LayerParams), the one place that knows it.
  static constexpr std::array fields{&AttentionParams::in_proj_weight,  &AttentionParams::in_proj_bias,
                                     &AttentionParams::out_proj_weight, &AttentionParams::out_proj_bias,
                                     &AttentionParams::norm_weight,     &AttentionParams::norm_bias};
};
// The feed-forward block's: linear1, linear2 and the layer's last norm.
struct FeedForwardParams {
  torch::Tensor linear1_weight, linear1_bias, linear2_weight, linear2_bias, norm_weight, norm_bias;
  static constexpr std::array fields{&FeedForwardParams::linear1_weight, &FeedForwardParams::linear1_bias,
                                     &FeedForwardParams::linear2_weight, &FeedForwardParams::linear2_bias,
                                     &FeedForwardParams::norm_weight,    &FeedForwardParams::norm_bias};
};
// A layer's: the self-attention, for a decoder layer the cross-attention, and the feed-forward
// block. Autograd takes parameters as one flat list, each block's in its `fields` order.
struct LayerParams {
  std::vector<AttentionParams> attentions;
  FeedForwardParams feed_forward;

  LayerParams() = default;
  explicit LayerParams(torch::TensorList flat) {
    std::size_t next = 0;
    auto fill = [&](auto& block) {
      for (auto field : block.fields) block.*field = flat[next++];
    };
    attentions.resize((flat.size() - FeedForwardParams::fields.size()) / AttentionParams::fields.size());
    for (auto& a : attentions) fill(a);
    fill(feed_forward);
  }
  std::vector<torch::Tensor> flat() const {
    std::vector<torch::Tensor> out;
    auto append = [&](const auto& block) {
      for (auto field : block.fields) out.push_back(block.*field);
    };
    for (const auto& a : attentions) append(a);
    append(feed_forward);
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
// A residual block's: post-norm, the norm of x + dropout(block(x)) (its mask in the norm's tape);
// pre-norm, the norm of the block's input and the residual's mask.
struct ResidualTape {
  NormTape norm;
  DropoutMask residual;
};
struct AttentionTape {
  torch::Tensor x, memory, projected, kv, attended;  // x: the block's input; memory and kv: the cross-attention's
  AttendTape attend;
  ResidualTape residual;
};
struct FeedForwardTape {
  torch::Tensor x, dropped;  // the block's input; relu's output after dropout
  DropoutMask mask;
  ResidualTape residual;
};
struct LayerTape : torch::CustomClassHolder {
  std::vector<AttentionTape> attentions;
  FeedForwardTape feed_forward;
};

struct AddNormGrads {
  // To the residual, to the block, to the norm's weight and bias (none without a norm).
  torch::Tensor dx, dr, dw = {}, db = {};
};
struct FeedForwardGrads {
  torch::Tensor dx, dw1, db1, dw2, db2;
};

enum class Layout { columns, rows };

// n floats of scratch, not initialized (a std::vector<float> zeroes them): for buffers a kernel
// writes whole before it reads them.
class Scratch {
 public:
  explicit Scratch(std::size_t n) : values_(new float[n]) {}
  float* data() { return values_.get(); }
  const float* data() const { return values_.get(); }

 private:
  std::unique_ptr<float[]> values_;
};

// One CPU level's kernels (level_kernels.hpp says what each computes). Masks are passed by value:
// a kernel's own copy, which the compiler knows none of its stores can change.
struct Kernels {
  void (*mask_values)(DropoutMask mask, std::int64_t first, std::int64_t n, float* out);
  torch::Tensor (*attend)(const torch::Tensor& qt, const torch::Tensor& kt, const torch::Tensor& vt, std::int64_t heads,
                          DropoutMask mask, AttendTape* tape);
  void (*attend_backward)(const torch::Tensor& d_out, const torch::Tensor& qt, const torch::Tensor& kt,
                          const torch::Tensor& vt, std::int64_t heads, const AttendTape& tape, const torch::Tensor& dqt,
                          const torch::Tensor& dkt, const torch::Tensor& dvt);
  torch::Tensor (*attend_sequences)(const torch::Tensor& qt, const torch::Tensor& kt, const torch::Tensor& vt,
                                    std::int64_t heads, std::int64_t sequences, DropoutMask mask, AttendTape* tape);
  void (*attend_sequences_backward)(const torch::Tensor& d_out, const torch::Tensor& qt, const torch::Tensor& kt,
                                    const torch::Tensor& vt, std::int64_t heads, std::int64_t sequences,
                                    const AttendTape& tape, const torch::Tensor& dqt, const torch::Tensor& dkt,
                                    const torch::Tensor& dvt);
  torch::Tensor (*add_norm)(const torch::Tensor& x, const torch::Tensor& r, const torch::Tensor& weight,
                            const torch::Tensor& bias, DropoutMask mask, double eps, NormTape* tape);
  AddNormGrads (*add_norm_backward)(const torch::Tensor& dy, const torch::Tensor& weight, const NormTape& tape);
  torch::Tensor (*add_dropout)(const torch::Tensor& x, const torch::Tensor& r, DropoutMask mask);
  torch::Tensor (*dropout_backward)(const torch::Tensor& dy, DropoutMask mask);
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

// How a layer runs: its heads, what its sequences are, and where its norms are.
struct LayerForm {
  std::int64_t heads = 1;
  // 0: the rows [S, E] are one sequence (attention over the minibatch, `attend`); N: the rows are N
  // sequences of S / N tokens each, sequence n's rows n S / N ..., (`attend_sequences`).
  std::int64_t sequences = 0;
  bool norm_first = false;  // pre-norm x + drop(block(norm(x))), else post-norm norm(x + drop(block(x)))
};

// One transformer layer, PyTorch's nn.TransformerEncoderLayer (no memory) or
// nn.TransformerDecoderLayer, as one autograd Function over the kernels, so that a training
// step has one graph node per layer instead of one per op. Post-norm (the paper's):
//   x = norm1(x + drop(self_attn(x)));  [x = norm2(x + drop(cross_attn(x, memory)));]
//   x = norm_last(x + drop(linear2(drop(relu(linear1(x))))))
// and pre-norm (norm_first): x = x + drop(block(norm(x))) for each block, the memory itself not
// normalized; with attn(x, m) = out_proj(attend(x W_q + b_q, m W_k + b_k, m W_v + b_v)) and
// W = in_proj_weight. The projections are computed as W x^T + b, the column layout attend reads:
// for q^T [E, S] and k^T, v^T [E, L], each row one dimension of every query or key, contiguous.
// The masks are drawn in the order of the op-by-op form.
//
// attend, with P_ij = e_ij / sum_l e_il, e_ij = exp(s_ij - max_l s_il), s_ij = q_i . k_j / sqrt(D),
// and M the mask (scale or 0): O_i = sum_j M_ij P_ij v_j = scale sum_{j kept} e_ij v_j / sum_l e_il,
// each row one pass over the keys. Its backward pass needs P and M: the tape keeps e with its sign
// bit set where dropped (e >= 0, so |e| and the sign are both exact) and each row's 1 / sum, one
// [H, S, L] buffer written once. With u = |e|, c_i = 1 / sum_l u_il, P = c u and A = M P:
//   dv_j = sum_i A_ij dO_i,  dP_ij = M_ij (dO_i . v_j),  dS_ij = P_ij (dP_ij - sum_l P_il dP_il),
//   dq_i = sum_j dS_ij k_j / sqrt(D),  dk_j = sum_i dS_ij q_i / sqrt(D),
// with c_i taken out of the sums over j. attend_sequences computes the same per sequence; with one
// key (attend_over = "sample") P = 1, so O = M v and dS = 0: q and k get no gradient, as in the
// op-by-op form.
//
// The small linear maps (N, K of 4 to 24: the projections, the out-projection and their
// gradients) are kernels too: LibTorch's addmm, mm and sum cost more in dispatch and OpenBLAS's
// packing than in arithmetic at these sizes, and their rounding depends on the CPU's BLAS kernel.
class Layer : public torch::autograd::Function<Layer> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x,
                               const c10::optional<torch::Tensor>& memory, torch::TensorList params, LayerForm form,
                               double p) {
    auto tape = c10::make_intrusive<LayerTape>();
    at::AutoDispatchBelowADInplaceOrView below_autograd;  // autograd's bookkeeping skipped: this is the node
    auto out = run(x, memory.value_or(torch::Tensor()), LayerParams(params), form, p, tape.get());
    ctx->save_for_backward(params.vec());
    // saved_data holds IValues; a capsule carries a C++ object that TorchScript never sees.
    ctx->saved_data["tape"] = c10::IValue::make_capsule(tape);
    ctx->saved_data["heads"] = form.heads;
    ctx->saved_data["sequences"] = form.sequences;
    ctx->saved_data["norm_first"] = form.norm_first;
    return out;
  }

  // The forward pass itself; without a tape (no backward pass to come), it keeps nothing.
  static torch::Tensor run(torch::Tensor x, const torch::Tensor& memory, const LayerParams& w, LayerForm form, double p,
                           LayerTape* tape) {
    const auto& k = kernels();
    const std::int64_t E = x.size(1);
    if (tape) tape->attentions.resize(w.attentions.size());
    for (std::size_t a = 0; a < w.attentions.size(); ++a) {
      const auto& in = w.attentions[a];
      AttentionTape* t = tape ? &tape->attentions[a] : nullptr;
      const auto input = block_input(x, in.norm_weight, in.norm_bias, form, t ? &t->residual : nullptr);
      torch::Tensor q, keys, values, projected, kv;
      const float *pw = in.in_proj_weight.data_ptr<float>(), *pb = in.in_proj_bias.data_ptr<float>();
      if (a == 0) {
        projected = k.linear_small(input, pw, pb, 3 * E, Layout::columns);
        q = projected.narrow(0, 0, E);
        keys = projected.narrow(0, E, E);
        values = projected.narrow(0, 2 * E, E);
      } else {
        projected = q = k.linear_small(input, pw, pb, E, Layout::columns);
        kv = k.linear_small(memory, pw + E * E, pb + E, 2 * E, Layout::columns);
        keys = kv.narrow(0, 0, E);
        values = kv.narrow(0, E, E);
      }
      AttendTape* attend_tape = t ? &t->attend : nullptr;
      const auto attended = form.sequences ? k.attend_sequences(q, keys, values, form.heads, form.sequences,
                                                                DropoutMask::draw(p), attend_tape)
                                           : k.attend(q, keys, values, form.heads, DropoutMask::draw(p), attend_tape);
      const auto r = k.linear_small(attended, in.out_proj_weight.data_ptr<float>(), in.out_proj_bias.data_ptr<float>(),
                                    E, Layout::rows);
      if (t) {
        t->x = input;
        t->memory = a == 0 ? torch::Tensor() : memory;
        t->projected = projected;
        t->kv = kv;
        t->attended = attended;
      }
      x = residual(x, r, in.norm_weight, in.norm_bias, form, p, t ? &t->residual : nullptr);
    }
    const auto& ff = w.feed_forward;
    FeedForwardTape* t = tape ? &tape->feed_forward : nullptr;
    const auto input = block_input(x, ff.norm_weight, ff.norm_bias, form, t ? &t->residual : nullptr);
    const auto mask = DropoutMask::draw(p);
    const auto r = k.feed_forward(input, ff, mask, t ? &t->dropped : nullptr);
    if (t) {
      t->x = input;
      t->mask = mask;
    }
    return residual(x, r, ff.norm_weight, ff.norm_bias, form, p, t ? &t->residual : nullptr);
  }

  // Each block's backward in reverse: the residual's (dx to x, dr to the block), then the block's,
  // whose input's gradient goes to x (through the input's norm, pre-norm).
  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx,
                                               torch::autograd::tensor_list grads) {
    const LayerParams w(ctx->get_saved_variables());
    at::AutoDispatchBelowADInplaceOrView below_autograd;
    const auto holder = ctx->saved_data["tape"].toCapsule();
    const auto* tape = static_cast<const LayerTape*>(holder.get());
    const LayerForm form{ctx->saved_data["heads"].toInt(), ctx->saved_data["sequences"].toInt(),
                         ctx->saved_data["norm_first"].toBool()};
    const auto& k = kernels();
    LayerParams dw;
    dw.attentions.resize(w.attentions.size());
    torch::Tensor d_memory;

    const auto& ff = tape->feed_forward;
    auto step = residual_backward(grads[0], w.feed_forward.norm_weight, form, ff.residual);
    const auto d_ff = k.feed_forward_backward(step.dr, ff.x, w.feed_forward, ff.mask, ff.dropped);
    torch::Tensor dx =
        form.norm_first ? through_norm(step, d_ff.dx, w.feed_forward.norm_weight, ff.residual) : step.dx.add_(d_ff.dx);
    dw.feed_forward = {.linear1_weight = d_ff.dw1,
                       .linear1_bias = d_ff.db1,
                       .linear2_weight = d_ff.dw2,
                       .linear2_bias = d_ff.db2,
                       .norm_weight = step.dw,
                       .norm_bias = step.db};

    for (std::size_t a = w.attentions.size(); a-- > 0;) {
      const auto& t = tape->attentions[a];
      const auto& in = w.attentions[a];
      auto& d = dw.attentions[a];
      step = residual_backward(dx, in.norm_weight, form, t.residual);
      const auto S = t.x.size(0), E = t.x.size(1);
      const auto options = t.x.options().requires_grad(false);
      // The out-projection's, then the attention's, then the projections' gradients.
      auto d_attended = torch::zeros({S, E}, options);
      d.out_proj_weight = torch::empty({E, E}, options);
      d.out_proj_bias = torch::empty({E}, options);
      k.linear_backward_columns(rle::inference::transpose_rows(step.dr).data_ptr<float>(), E, S, t.attended,
                                in.out_proj_weight, d.out_proj_weight.data_ptr<float>(),
                                d.out_proj_bias.data_ptr<float>(), d_attended.data_ptr<float>());
      // dL/d(W x^T + b) in its column layout, for q, k and v.
      auto d_projected = torch::zeros({(a == 0 ? 3 : 1) * E, S}, options);
      auto d_kv = a == 0 ? d_projected.narrow(0, E, 2 * E) : torch::zeros({2 * E, t.memory.size(0)}, options);
      auto dq = d_projected.narrow(0, 0, E), dk = d_kv.narrow(0, 0, E), dv = d_kv.narrow(0, E, E);
      d.in_proj_weight = torch::empty({3 * E, E}, options);
      d.in_proj_bias = torch::empty({3 * E}, options);
      float *pw = d.in_proj_weight.data_ptr<float>(), *pb = d.in_proj_bias.data_ptr<float>();
      const torch::Tensor queries = a == 0 ? t.projected.narrow(0, 0, E) : t.projected,
                          kv = a == 0 ? t.projected.narrow(0, E, 2 * E) : t.kv;
      if (form.sequences)
        k.attend_sequences_backward(d_attended, queries, kv.narrow(0, 0, E), kv.narrow(0, E, E), form.heads,
                                    form.sequences, t.attend, dq, dk, dv);
      else
        k.attend_backward(d_attended, queries, kv.narrow(0, 0, E), kv.narrow(0, E, E), form.heads, t.attend, dq, dk,
                          dv);
      // The gradient of the block's input, to which the projections' is added: post-norm, the
      // residual's gradient itself (x is the block's input); pre-norm, a new one, then the norm's.
      auto d_input = form.norm_first ? torch::zeros({S, E}, options) : step.dx;
      if (a == 0) {
        k.linear_backward_columns(d_projected.data_ptr<float>(), 3 * E, S, t.x, in.in_proj_weight, pw, pb,
                                  d_input.data_ptr<float>());
      } else {
        k.linear_backward_columns(dq.data_ptr<float>(), E, S, t.x, in.in_proj_weight.narrow(0, 0, E), pw, pb,
                                  d_input.data_ptr<float>());
        d_memory = torch::zeros({t.memory.size(0), E}, options);
        k.linear_backward_columns(d_kv.data_ptr<float>(), 2 * E, t.memory.size(0), t.memory,
                                  in.in_proj_weight.narrow(0, E, 2 * E), pw + E * E, pb + E,
                                  d_memory.data_ptr<float>());
      }
      dx = form.norm_first ? through_norm(step, d_input, in.norm_weight, t.residual) : d_input;
      d.norm_weight = step.dw;
      d.norm_bias = step.db;
    }
    torch::autograd::tensor_list out{dx, d_memory};
    const auto flat = dw.flat();
    out.insert(out.end(), flat.begin(), flat.end());
    out.emplace_back();  // form
    out.emplace_back();  // p
    return out;
  }

 private:
  // What a block reads: x, or (pre-norm) x normalized, its norm kept on the tape.
  static torch::Tensor block_input(const torch::Tensor& x, const torch::Tensor& weight, const torch::Tensor& bias,
                                   LayerForm form, ResidualTape* tape) {
    if (!form.norm_first) return x;
    return kernels().add_norm(x, torch::zeros_like(x), weight, bias, DropoutMask(), 1e-5, tape ? &tape->norm : nullptr);
  }
  // The block's output r joined to x: norm(x + drop(r)), or (pre-norm) x + drop(r).
  static torch::Tensor residual(const torch::Tensor& x, const torch::Tensor& r, const torch::Tensor& weight,
                                const torch::Tensor& bias, LayerForm form, double p, ResidualTape* tape) {
    const auto mask = DropoutMask::draw(p);
    if (form.norm_first) {
      if (tape) tape->residual = mask;
      return kernels().add_dropout(x, r, mask);
    }
    return kernels().add_norm(x, r, weight, bias, mask, 1e-5, tape ? &tape->norm : nullptr);
  }
  // The residual's backward from dy: dx (to x directly) and dr (to the block's output); post-norm,
  // also the norm's dw and db.
  static AddNormGrads residual_backward(const torch::Tensor& dy, const torch::Tensor& weight, LayerForm form,
                                        const ResidualTape& tape) {
    if (!form.norm_first) return kernels().add_norm_backward(dy, weight, tape.norm);
    return {.dx = dy, .dr = kernels().dropout_backward(dy, tape.residual)};
  }
  // Pre-norm: x's whole gradient, the residual's dx plus the block input's gradient d_input through
  // the input's norm, whose dw and db go into `step`.
  static torch::Tensor through_norm(AddNormGrads& step, const torch::Tensor& d_input, const torch::Tensor& weight,
                                    const ResidualTape& tape) {
    const auto norm = kernels().add_norm_backward(d_input, weight, tape.norm);
    step.dw = norm.dw;
    step.db = norm.db;
    return step.dx + norm.dx;
  }
};

}  // namespace tqn
