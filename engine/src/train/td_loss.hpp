// The DQN loss as one autograd node: mean_i w_i l(Q(s_i, a_i) - y_i), l the squared error or
// Huber's (smooth L1, beta 1), with w the replay's importance weights (1 for uniform replay).
// Written as LibTorch ops it is gather, sub, pow or smooth_l1_loss, mul and mean: five graph
// nodes and a dozen ops backward, whose dispatch costs more than their arithmetic at these batch sizes. Its
// gradient is one number per row, d_i = (1/B w_i) l'(Q(s_i, a_i) - y_i) at a_i (0 elsewhere),
// which this computes with the float operations LibTorch's backward formulas take, in their order:
// the same bits (unit-tested), so runs do not change.
#pragma once

#include <ATen/core/Tensor.h>

namespace rle::engine {

// q_all [B, actions] (with its graph), predicted = Q(s_i, a_i) [B] (detached), actions [B, 1]
// int64, td_target and weights [B]. Returns the loss (a 0-dim tensor with a graph to q_all).
at::Tensor td_loss(const at::Tensor& q_all, const at::Tensor& predicted, const at::Tensor& actions,
                   const at::Tensor& td_target, const at::Tensor& weights, bool huber);

}  // namespace rle::engine
