#include "train/adam.hpp"

#include <torch/serialize/archive.h>

#include <cmath>

#include "errors.hpp"

// The loops are compiled for AVX2 and the x86-64 baseline (the same numbers: no FMA contraction,
// the same order), with -fno-math-errno (engine/CMakeLists.txt) so that sqrt vectorizes.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define RLE_ADAM_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define RLE_ADAM_CLONES
#endif

namespace rle::engine {

Adam::Adam(std::vector<at::Tensor> parameters, double learning_rate, double eps, double beta1, double beta2)
    : parameters_(std::move(parameters)), learning_rate_(learning_rate), eps_(eps), beta1_(beta1), beta2_(beta2) {
  std::size_t total = 0;
  for (const auto& p : parameters_) {
    if (p.scalar_type() != at::kFloat || !p.is_contiguous())
      throw BadInput("the optimizer needs contiguous float32 parameters");
    total += static_cast<std::size_t>(p.numel());
  }
  exp_avg_.assign(total, 0.0f);
  exp_avg_sq_.assign(total, 0.0f);
}

namespace {

// The gradient's memory, made contiguous first if autograd left it strided.
float* gradient(at::Tensor& p) {
  if (!p.grad().is_contiguous()) p.mutable_grad() = p.grad().contiguous();
  return p.mutable_grad().data_ptr<float>();
}

}  // namespace

void Adam::zero_grad() {
  for (auto& p : parameters_) p.mutable_grad().reset();
}

RLE_ADAM_CLONES double Adam::clip_grad_norm(double max_norm) {
  double sums[8] = {};  // independent chains, so that the loop vectorizes; a fixed order
  for (auto& p : parameters_) {
    if (!p.grad().defined()) continue;
    const float* g = gradient(p);
    const std::int64_t n = p.numel();
    std::int64_t i = 0;
    for (; i + 8 <= n; i += 8)
      for (int k = 0; k < 8; ++k) sums[k] += static_cast<double>(g[i + k]) * g[i + k];
    for (; i < n; ++i) sums[0] += static_cast<double>(g[i]) * g[i];
  }
  const double norm =
      std::sqrt(((sums[0] + sums[1]) + (sums[2] + sums[3])) + ((sums[4] + sums[5]) + (sums[6] + sums[7])));
  const auto factor = static_cast<float>(max_norm / (norm + 1e-6));
  if (factor < 1.0f)
    for (auto& p : parameters_) {
      if (!p.grad().defined()) continue;
      float* g = gradient(p);
      for (std::int64_t i = 0, n = p.numel(); i < n; ++i) g[i] *= factor;
    }
  return norm;
}

RLE_ADAM_CLONES void Adam::step() {
  ++steps_;
  // LibTorch computes these in double and applies them as float scalars.
  const double correction1 = 1 - std::pow(beta1_, static_cast<double>(steps_));
  const double correction2 = 1 - std::pow(beta2_, static_cast<double>(steps_));
  const auto b1 = static_cast<float>(beta1_), b2 = static_cast<float>(beta2_);
  const auto a1 = static_cast<float>(1 - beta1_), a2 = static_cast<float>(1 - beta2_);
  const auto root2 = static_cast<float>(std::sqrt(correction2)), eps = static_cast<float>(eps_);
  const auto step_size = static_cast<float>(-(learning_rate_ / correction1));
  std::size_t offset = 0;
  for (auto& p : parameters_) {
    const auto n = static_cast<std::size_t>(p.numel());
    if (p.grad().defined()) {
      const float* g = gradient(p);
      float* w = p.data_ptr<float>();
      float *m = exp_avg_.data() + offset, *v = exp_avg_sq_.data() + offset;
      for (std::size_t i = 0; i < n; ++i) {
        m[i] = m[i] * b1 + a1 * g[i];                       // exp_avg.mul_(beta1).add_(grad, 1 - beta1)
        v[i] = v[i] * b2 + a2 * g[i] * g[i];                // exp_avg_sq.mul_(beta2).addcmul_(grad, grad, 1 - beta2)
        const float denom = std::sqrt(v[i]) / root2 + eps;  // (exp_avg_sq.sqrt() / sqrt(bc2)).add_(eps)
        w[i] = w[i] + step_size * m[i] / denom;             // p.addcdiv_(exp_avg, denom, -lr / bc1)
      }
    }
    offset += n;
  }
}

void Adam::save(torch::serialize::OutputArchive& archive) const {
  const auto n = static_cast<std::int64_t>(exp_avg_.size());
  archive.write("steps", at::tensor({steps_}));
  archive.write("exp_avg", at::from_blob(const_cast<float*>(exp_avg_.data()), {n}, at::kFloat).clone());
  archive.write("exp_avg_sq", at::from_blob(const_cast<float*>(exp_avg_sq_.data()), {n}, at::kFloat).clone());
}

void Adam::load(torch::serialize::InputArchive& archive) {
  at::Tensor steps, m, v;
  archive.read("steps", steps);
  archive.read("exp_avg", m);
  archive.read("exp_avg_sq", v);
  const auto n = static_cast<std::int64_t>(exp_avg_.size());
  if (m.numel() != n || v.numel() != n || m.scalar_type() != at::kFloat || v.scalar_type() != at::kFloat)
    throw BadInput("the optimizer state is for other parameters");
  steps_ = steps.item<std::int64_t>();
  std::copy_n(m.contiguous().data_ptr<float>(), n, exp_avg_.begin());
  std::copy_n(v.contiguous().data_ptr<float>(), n, exp_avg_sq_.begin());
}

}  // namespace rle::engine
