// Dense layers for network plugins: linear_rows for forward() on one observation; for
// QNetwork::act fast paths, small dense layers on one vector, accumulated in double, reading the
// parameters where LibTorch keeps them (contiguous float32, updated in place); and ReLU stacks as
// one autograd node on rle/kernels/dense.hpp's products, compiled per CPU level.
#pragma once

#include <ATen/core/LegacyTypeDispatch.h>
#include <torch/csrc/autograd/custom_function.h>
#include <torch/nn/modules/linear.h>
#include <torch/types.h>

#include <algorithm>
#include <cmath>
#include <span>
#include <tuple>
#include <utility>
#include <vector>

namespace rle::inference {

// The kernels of rle/kernels/dense.hpp, one table per CPU level.
struct DenseKernels {
  void (*linear)(const float* w, const float* b, std::int64_t in, const double* x, double* y, std::int64_t count);
  // C [P, Q] = A B (+ bias per row): dense.hpp says how A and B are read and in what order it sums.
  void (*gemm)(const float* a, std::int64_t ap, std::int64_t ar, const float* b, std::int64_t ldb, float* c,
               std::int64_t ldc, std::int64_t P, std::int64_t Q, std::int64_t R, const float* bias);
  void (*row_sums)(const float* x, std::int64_t P, std::int64_t Q, float* out);
  void (*transpose)(const float* x, std::int64_t rows, std::int64_t cols, float* out);
  void (*relu)(float* x, std::int64_t n);
  void (*relu_backward)(const float* y, float* d, std::int64_t n);
};

}  // namespace rle::inference

#define RLE_KERNELS_FILE "rle/kernels/dense.hpp"
#include "rle/kernels/each_level.hpp"

namespace rle::inference {

// This CPU's dense kernels.
inline const DenseKernels& dense() { return RLE_SIMD_PICK(rle::inference, kernels); }

// y = W[rows] x + b[rows] for the rows [first, first + count) of a [out, in] weight.
inline void linear(const torch::Tensor& weight, const torch::Tensor& bias, const std::vector<double>& x,
                   std::vector<double>& y, std::int64_t first = 0, std::int64_t count = -1) {
  const std::int64_t in = weight.size(1);
  if (count < 0) count = weight.size(0) - first;
  y.resize(static_cast<std::size_t>(count));
  dense().linear(weight.data_ptr<float>() + first * in, bias.data_ptr<float>() + first, in, x.data(), y.data(), count);
}

inline void relu(std::vector<double>& x) {
  for (double& v : x) v = v > 0 ? v : 0;
}

// nn.LayerNorm over the whole vector (biased variance).
inline void layer_norm(std::vector<double>& x, const torch::Tensor& weight, const torch::Tensor& bias, double eps) {
  double mean = 0, var = 0;
  for (double v : x) mean += v;
  mean /= static_cast<double>(x.size());
  for (double v : x) var += (v - mean) * (v - mean);
  var /= static_cast<double>(x.size());
  const float* w = weight.data_ptr<float>();
  const float* b = bias.data_ptr<float>();
  const double inv = 1.0 / std::sqrt(var + eps);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = (x[i] - mean) * inv * w[i] + b[i];
}

// F::linear(x, weight, bias) for x [B, in]; a single row as a matrix-vector product: GEMM would
// pack the whole weight for one row, most of a batch-1 forward's time with OpenBLAS (MLP: 26 ->
// 8 us). LibTorch ops, so autograd and dropout work as ever.
inline torch::Tensor linear_rows(const torch::Tensor& x, const torch::Tensor& weight, const torch::Tensor& bias) {
  if (x.dim() == 2 && x.size(0) == 1) return torch::addmv(bias, weight, x[0]).unsqueeze(0);
  return torch::addmm(bias, x, weight.t());
}

// w [rows, cols] as [cols, rows], so that loops over the rows read contiguous memory.
inline std::vector<float> transposed(const torch::Tensor& w) {
  const std::int64_t rows = w.size(0), cols = w.size(1);
  std::vector<float> out(static_cast<std::size_t>(rows * cols));
  const float* p = w.data_ptr<float>();
  for (std::int64_t r = 0; r < rows; ++r)
    for (std::int64_t c = 0; c < cols; ++c) out[static_cast<std::size_t>(c * rows + r)] = p[r * cols + c];
  return out;
}

// x [rows, cols] as [cols, rows], a new tensor.
inline torch::Tensor transpose_rows(const torch::Tensor& x_in) {
  const auto x = x_in.contiguous();
  auto out = torch::empty({x.size(1), x.size(0)}, x.options().requires_grad(false));
  dense().transpose(x.data_ptr<float>(), x.size(0), x.size(1), out.data_ptr<float>());
  return out;
}

// Linear layers with ReLU between them (not after the last) as one autograd node on dense.hpp's
// products, fused multiply-adds in a fixed order on every CPU level (not the BLAS's, whose order
// depends on the CPU): a training step's graph gets one node for the stack instead of two per
// layer. Inside, activations are kept in column layout [features, batch], so that every product
// runs along the batch (or, for a weight gradient, along the wider of its two sides) without
// copying the weights. params: weight, bias, ... .
class ReluStack : public torch::autograd::Function<ReluStack> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x,
                               torch::TensorList params) {
    at::AutoDispatchBelowADInplaceOrView below_autograd;  // this is the node
    std::vector<torch::Tensor> inputs;                    // each layer's input, in column layout
    auto y = run(x, params, &inputs);
    ctx->save_for_backward(params.vec());
    ctx->saved_data["inputs"] = inputs;
    return y;
  }

  // [B, in] -> [B, out]; `inputs`, if given, gets each layer's input in column layout.
  static torch::Tensor run(const torch::Tensor& x, torch::TensorList params, std::vector<torch::Tensor>* inputs) {
    const std::int64_t B = x.size(0);
    torch::Tensor h = transpose_rows(x);
    for (std::size_t i = 0; i < params.size(); i += 2) {
      if (inputs) inputs->push_back(h);
      const auto w = params[i].contiguous(), b = params[i + 1].contiguous();
      const std::int64_t out = w.size(0), in = w.size(1);
      auto y = torch::empty({out, B}, h.options().requires_grad(false));
      dense().gemm(w.data_ptr<float>(), in, 1, h.data_ptr<float>(), B, y.data_ptr<float>(), B, out, B, in,
                   b.data_ptr<float>());
      if (i + 2 < params.size()) dense().relu(y.data_ptr<float>(), y.numel());
      h = y;
    }
    return transpose_rows(h);
  }

  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx,
                                               torch::autograd::tensor_list grads) {
    const auto params = ctx->get_saved_variables();
    at::AutoDispatchBelowADInplaceOrView below_autograd;
    const auto inputs = ctx->saved_data["inputs"].toTensorVector();
    torch::autograd::tensor_list out(1 + params.size());
    torch::Tensor d = transpose_rows(grads[0]);  // dL/dy in column layout [out, B]
    const std::int64_t B = d.size(1);
    for (std::size_t layer = params.size() / 2; layer-- > 0;) {
      const auto& input = inputs[layer];  // [in, B]
      const auto w = params[2 * layer].contiguous();
      const std::int64_t out_width = w.size(0), in = w.size(1);
      const auto options = input.options().requires_grad(false);
      auto db = torch::empty({out_width}, options);
      dense().row_sums(d.data_ptr<float>(), out_width, B, db.data_ptr<float>());
      out[2 + 2 * layer] = db;
      // dW = dY^T X [out, in], along the wider side: with the input's rows (16 or more wide), or
      // as dW^T = X^T dY [in, out] with the output's.
      auto dw = torch::empty({out_width, in}, options);
      if (in >= 16) {
        const auto x = transpose_rows(input);  // [B, in]
        dense().gemm(d.data_ptr<float>(), B, 1, x.data_ptr<float>(), in, dw.data_ptr<float>(), in, out_width, in, B,
                     nullptr);
      } else {
        const auto dy = transpose_rows(d);  // [B, out]
        auto dwt = torch::empty({in, out_width}, options);
        dense().gemm(input.data_ptr<float>(), B, 1, dy.data_ptr<float>(), out_width, dwt.data_ptr<float>(), out_width,
                     in, out_width, B, nullptr);
        dw = transpose_rows(dwt);
      }
      out[1 + 2 * layer] = dw;
      const bool input_grad = layer > 0 || ctx->needs_input_grad(0);
      if (!input_grad) break;
      // dX^T = W^T dY^T [in, B], then ReLU's backward (where the layer's input, a ReLU's output, is 0: none).
      auto dx = torch::empty({in, B}, options);
      dense().gemm(w.data_ptr<float>(), 1, in, d.data_ptr<float>(), B, dx.data_ptr<float>(), B, in, B, out_width,
                   nullptr);
      if (layer > 0) dense().relu_backward(input.data_ptr<float>(), dx.data_ptr<float>(), dx.numel());
      d = dx;
    }
    out[0] = ctx->needs_input_grad(0) ? transpose_rows(d) : torch::Tensor();
    return out;
  }
};

// forward() of linear layers with ReLU between them (not after the last), for their weights and
// biases in order: one autograd node, or none without autograd.
inline torch::Tensor relu_stack(const std::vector<torch::Tensor>& params, const torch::Tensor& x) {
  if (!torch::GradMode::is_enabled()) return ReluStack::run(x, params, nullptr);
  return ReluStack::apply(x, torch::TensorList(params));
}

// The same on one vector in double, the output written to `out` (fast paths).
inline void relu_stack(const std::vector<torch::Tensor>& params, std::vector<double> x, std::span<float> out) {
  std::vector<double> y;
  for (std::size_t i = 0; i < params.size(); i += 2) {
    linear(params[i], params[i + 1], x, y);
    if (i + 2 < params.size()) relu(y);
    std::swap(x, y);
  }
  std::copy(x.begin(), x.end(), out.begin());
}

}  // namespace rle::inference
