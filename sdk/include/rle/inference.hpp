// Helpers for acting: linear_rows for forward() on one observation, and for QNetwork::act fast
// paths small dense layers on one vector, accumulated in double, reading the parameters where
// LibTorch keeps them (contiguous float32, updated in place).
#pragma once

#include <ATen/core/LegacyTypeDispatch.h>
#include <torch/csrc/autograd/custom_function.h>
#include <torch/nn/modules/linear.h>
#include <torch/types.h>

#include <algorithm>
#include <cmath>
#include <span>
#include <vector>

namespace rle::inference {

// Compiled for AVX2 and for the x86-64 baseline, picked by CPU at load time; the same numbers on
// both (no FMA contraction: the SDK builds with -ffp-contract=off; the same summation order).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define RLE_INFERENCE_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define RLE_INFERENCE_CLONES
#endif

// y = W[rows] x + b[rows] for the rows [first, first + count) of a [out, in] weight.
RLE_INFERENCE_CLONES inline void linear(const torch::Tensor& weight, const torch::Tensor& bias, const std::vector<double>& x,
                   std::vector<double>& y, std::int64_t first = 0, std::int64_t count = -1) {
  const std::int64_t in = weight.size(1);
  if (count < 0) count = weight.size(0) - first;
  const float* w = weight.data_ptr<float>() + first * in;
  const float* b = bias.data_ptr<float>() + first;
  y.assign(static_cast<std::size_t>(count), 0.0);
  for (std::int64_t r = 0; r < count; ++r) {
    const float* row = w + r * in;
    double s[8] = {};  // independent chains: the multiply-adds overlap, and vectorize
    std::int64_t i = 0;
    for (; i + 8 <= in; i += 8)
      for (int k = 0; k < 8; ++k) s[k] += static_cast<double>(row[i + k]) * x[static_cast<std::size_t>(i + k)];
    for (; i < in; ++i) s[0] += static_cast<double>(row[i]) * x[static_cast<std::size_t>(i)];
    y[static_cast<std::size_t>(r)] = b[r] + (((s[0] + s[1]) + (s[2] + s[3])) + ((s[4] + s[5]) + (s[6] + s[7])));
  }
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

// Linear layers with ReLU between them (not after the last) as one autograd node: a training
// step's graph gets one node for the stack instead of two per layer, and its backward pass runs
// the products autograd would, in its layouts (the same numbers). params: weight, bias, ... .
class ReluStack : public torch::autograd::Function<ReluStack> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x, torch::TensorList params) {
    at::AutoDispatchBelowADInplaceOrView below_autograd;  // this is the node
    std::vector<torch::Tensor> inputs;  // of the layers after the first: ReLU outputs
    auto y = run(x, params, &inputs);
    ctx->save_for_backward(params.vec());
    ctx->saved_data["inputs"] = inputs;
    ctx->saved_data["x"] = x;
    return y;
  }

  static torch::Tensor run(torch::Tensor x, torch::TensorList params, std::vector<torch::Tensor>* inputs) {
    for (std::size_t i = 0; i < params.size(); i += 2) {
      if (inputs && i > 0) inputs->push_back(x);
      x = linear_rows(x, params[i], params[i + 1]);
      if (i + 2 < params.size()) x = torch::relu(x);
    }
    return x;
  }

  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx, torch::autograd::tensor_list grads) {
    const auto params = ctx->get_saved_variables();
    at::AutoDispatchBelowADInplaceOrView below_autograd;
    const auto inputs = ctx->saved_data["inputs"].toTensorVector();
    const auto x = ctx->saved_data["x"].toTensor();
    torch::autograd::tensor_list out(1 + params.size());
    torch::Tensor d = grads[0];
    for (std::size_t layer = params.size() / 2; layer-- > 0;) {
      const auto& in = layer == 0 ? x : inputs[layer - 1];
      out[1 + 2 * layer] = d.t().mm(in), out[2 + 2 * layer] = d.sum(0);
      if (layer == 0 && !ctx->needs_input_grad(0)) break;
      d = d.mm(params[2 * layer]);
      if (layer > 0) d = at::threshold_backward(d, in, 0);  // ReLU's: where its output is 0, none
    }
    out[0] = ctx->needs_input_grad(0) ? d : torch::Tensor();
    return out;
  }
};

// forward() of linear layers with ReLU between them (not after the last), through linear_rows.
inline torch::Tensor relu_stack(const std::vector<torch::nn::Linear>& layers, const torch::Tensor& x) {
  std::vector<torch::Tensor> params;
  for (const auto& layer : layers) params.insert(params.end(), {layer->weight, layer->bias});
  if (!torch::GradMode::is_enabled()) return ReluStack::run(x, params, nullptr);
  return ReluStack::apply(x, torch::TensorList(params));
}

// The same on one vector in double, the output written to `out` (fast paths).
inline void relu_stack(const std::vector<torch::nn::Linear>& layers, std::vector<double> x, std::span<float> out) {
  std::vector<double> y;
  for (std::size_t i = 0; i < layers.size(); ++i) {
    linear(layers[i]->weight, layers[i]->bias, x, y);
    if (i + 1 < layers.size()) relu(y);
    std::swap(x, y);
  }
  std::copy(x.begin(), x.end(), out.begin());
}

}  // namespace rle::inference
