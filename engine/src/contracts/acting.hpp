// Q(s, .) for one observation, as acting needs it, in training and in greedy evaluation alike.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include <ATen/core/Tensor.h>

namespace rle {
class QNetwork;
}  // namespace rle

namespace rle::engine {

// Through the network's batch-1 fast path (QNetwork::act) when `fast` and the network has one, else
// through forward() on a [1, obs] batch; without autograd, denormals flushed. The network's mode
// (train or eval) is the caller's. The values are valid until the next call; forward()'s may have
// another count than the network's actions, which the caller checks.
class ActingQValues {
 public:
  explicit ActingQValues(std::int64_t n_actions);
  std::span<const float> operator()(QNetwork& network, std::span<const float> observation, bool fast);

 private:
  std::vector<float> fast_;  // the fast path's values
  at::Tensor forward_;       // forward()'s
};

}  // namespace rle::engine
