// Helpers for acting: linear_rows for forward() on one observation, and for QNetwork::act fast
// paths small dense layers on one vector, accumulated in double, reading the parameters where
// LibTorch keeps them (contiguous float32, updated in place).
#pragma once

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

// forward() of linear layers with ReLU between them (not after the last), through linear_rows.
inline torch::Tensor relu_stack(const std::vector<torch::nn::Linear>& layers, torch::Tensor x) {
  for (std::size_t i = 0; i < layers.size(); ++i) {
    x = linear_rows(x, layers[i]->weight, layers[i]->bias);
    if (i + 1 < layers.size()) x = torch::relu(x);
  }
  return x;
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
