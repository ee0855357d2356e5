// Dense layers for network plugins: linear_rows for forward() on one observation; for
// QNetwork::act fast paths, small dense layers on one vector, accumulated in double, reading the
// parameters where LibTorch keeps them (contiguous float32, updated in place); and ReLU stacks as
// one autograd node whose narrow layers run rle/kernels/dense.hpp, compiled per CPU level.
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
  void (*narrow_forward)(const float* x, const float* w, const float* b, std::int64_t S, std::int64_t K, std::int64_t N,
                         float* y);
  void (*narrow_backward)(const float* dy, const float* x, const float* w, std::int64_t S, std::int64_t K,
                          std::int64_t N, float* dw, float* dx);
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

// A layer with a narrow output (at most 16 wide: a Q-network's last layer, one output per
// action), where GEMM packs more than it multiplies: row by row on rle::simd's vectors along the
// input, each sum in a fixed order. x [S, in], weight [out, in]; each returns new tensors.
struct NarrowLinear {
  // Batch 1 goes through linear_rows' matrix-vector product instead.
  static bool applies(const torch::Tensor& x, const torch::Tensor& weight) {
    return x.size(0) > 1 && weight.size(0) <= 16;
  }

  // y_in = b_n + <x_i, W_n>.
  static torch::Tensor forward(const torch::Tensor& x_in, const torch::Tensor& weight, const torch::Tensor& bias) {
    const auto x = x_in.contiguous();
    const std::int64_t S = x.size(0), K = weight.size(1), N = weight.size(0);
    auto y = torch::empty({S, N}, x.options().requires_grad(false));
    dense().narrow_forward(x.data_ptr<float>(), weight.data_ptr<float>(), bias.data_ptr<float>(), S, K, N,
                           y.data_ptr<float>());
    return y;
  }

  // For dy [S, N] and the layer's input x: dW_n = sum_i dy_in x_i (in order of the rows) and, when
  // wanted, dx_i = sum_n dy_in W_n (fused multiply-adds in order of n).
  static std::pair<torch::Tensor, torch::Tensor> backward(const torch::Tensor& dy_in, const torch::Tensor& x_in,
                                                          const torch::Tensor& weight, bool input_grad) {
    const auto dy = dy_in.contiguous(), x = x_in.contiguous();
    const std::int64_t S = x.size(0), K = weight.size(1), N = weight.size(0);
    const auto options = x.options().requires_grad(false);
    auto dw = torch::zeros({N, K}, options);
    auto dx = input_grad ? torch::empty({S, K}, options) : torch::Tensor();
    dense().narrow_backward(dy.data_ptr<float>(), x.data_ptr<float>(), weight.data_ptr<float>(), S, K, N,
                            dw.data_ptr<float>(), input_grad ? dx.data_ptr<float>() : nullptr);
    return {dw, dx};
  }
};

// Linear layers with ReLU between them (not after the last) as one autograd node: a training
// step's graph gets one node for the stack instead of two per layer. Layers of at most 16 outputs
// (above: a Q-network's last) run NarrowLinear's loops, the others LibTorch's products, as
// autograd would run them. params:
// weight, bias, ... .
class ReluStack : public torch::autograd::Function<ReluStack> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x,
                               torch::TensorList params) {
    at::AutoDispatchBelowADInplaceOrView below_autograd;  // this is the node
    std::vector<torch::Tensor> inputs;                    // of the layers after the first: ReLU outputs
    auto y = run(x, params, &inputs);
    ctx->save_for_backward(params.vec());
    ctx->saved_data["inputs"] = inputs;
    ctx->saved_data["x"] = x;
    return y;
  }

  static torch::Tensor run(torch::Tensor x, torch::TensorList params, std::vector<torch::Tensor>* inputs) {
    for (std::size_t i = 0; i < params.size(); i += 2) {
      if (inputs && i > 0) inputs->push_back(x);
      x = NarrowLinear::applies(x, params[i]) ? NarrowLinear::forward(x, params[i], params[i + 1])
                                              : linear_rows(x, params[i], params[i + 1]);
      if (i + 2 < params.size()) x = torch::relu(x);
    }
    return x;
  }

  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx,
                                               torch::autograd::tensor_list grads) {
    const auto params = ctx->get_saved_variables();
    at::AutoDispatchBelowADInplaceOrView below_autograd;
    const auto inputs = ctx->saved_data["inputs"].toTensorVector();
    const auto x = ctx->saved_data["x"].toTensor();
    torch::autograd::tensor_list out(1 + params.size());
    torch::Tensor d = grads[0];
    for (std::size_t layer = params.size() / 2; layer-- > 0;) {
      const auto& in = layer == 0 ? x : inputs[layer - 1];
      const auto& weight = params[2 * layer];
      const bool input_grad = layer > 0 || ctx->needs_input_grad(0);
      out[2 + 2 * layer] = d.sum(0);
      if (NarrowLinear::applies(in, weight)) {
        std::tie(out[1 + 2 * layer], d) = NarrowLinear::backward(d, in, weight, input_grad);
      } else {
        out[1 + 2 * layer] = d.t().mm(in);
        if (input_grad) d = d.mm(weight);
      }
      if (!input_grad) break;
      if (layer > 0) d = at::threshold_backward(d, in, 0);  // ReLU's: where its output is 0, none
    }
    out[0] = ctx->needs_input_grad(0) ? d : torch::Tensor();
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
