#include "contracts/acting.hpp"

#include <torch/torch.h>

#include <algorithm>

#include "rle/network.hpp"
#include "runtime/denormals.hpp"

namespace rle::engine {

ActingQValues::ActingQValues(std::int64_t n_actions)
    : fast_(static_cast<std::size_t>(std::max<std::int64_t>(n_actions, 0))) {}

std::span<const float> ActingQValues::operator()(QNetwork& network, std::span<const float> observation, bool fast) {
  c10::InferenceMode inference;
  FlushDenormals ftz;
  if (fast && network.act(observation, fast_)) return fast_;
  const auto batch = torch::from_blob(const_cast<float*>(observation.data()),
                                      {1, static_cast<std::int64_t>(observation.size())}, torch::kFloat32);
  forward_ = network.forward(batch).contiguous();
  return {forward_.data_ptr<float>(), static_cast<std::size_t>(forward_.numel())};
}

}  // namespace rle::engine
