// Adam with gradient-norm clipping, as torch::optim::Adam and torch::nn::utils::clip_grad_norm_
// compute them, in one pass over all parameters' memory instead of about 8 LibTorch ops per
// parameter tensor per step: the TQN has 66 tensors, and those ops cost more than its whole
// arithmetic. Same formulas in the same order; the one difference is rounding (LibTorch fuses
// some multiply-adds, and sums the norm in float), within 1e-6 relative per step (unit-tested).
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <vector>

namespace torch::serialize {
class InputArchive;
class OutputArchive;
}  // namespace torch::serialize

namespace rle::engine {

class Adam {
 public:
  Adam(std::vector<at::Tensor> parameters, double learning_rate, double eps, double beta1 = 0.9, double beta2 = 0.999);

  // Drops the gradients (PyTorch's set_to_none): the next backward pass writes them afresh.
  void zero_grad();
  // Scales the gradients so that their global L2 norm is at most max_norm (factor
  // max_norm / (norm + 1e-6), as LibTorch); returns the norm before clipping.
  double clip_grad_norm(double max_norm);
  // One Adam step on every parameter that has a gradient.
  void step();

  void save(torch::serialize::OutputArchive& archive) const;
  void load(torch::serialize::InputArchive& archive);

 private:
  std::vector<at::Tensor> parameters_;
  std::vector<float> exp_avg_, exp_avg_sq_;  // all parameters, concatenated
  std::int64_t steps_ = 0;
  double learning_rate_, eps_, beta1_, beta2_;
};

}  // namespace rle::engine
