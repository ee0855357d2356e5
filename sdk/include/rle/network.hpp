// QNetwork: observations [B, obs] -> Q-values [B, n_actions]. The only SDK header that needs
// LibTorch; environment, replay and explorer plugins never include it.
#pragma once

#include <torch/nn/module.h>
#include <torch/types.h>
#include <torch/version.h>

#include <cstdint>
#include <memory>
#include <span>
#include <string_view>

#include "rle/config.hpp"
#include "rle/plugin.hpp"

namespace rle {

struct NetworkContext {
  std::int64_t observation_size = 0;
  std::int64_t n_actions = 0;
};

// The engine builds the online and the target network with two calls of the same factory and
// copies parameters and buffers from one to the other, so both must be registered.
class QNetwork : public torch::nn::Module {
 public:
  virtual torch::Tensor forward(torch::Tensor observations) = 0;

  // Optional fast path for acting: the Q-values of one observation, without autograd or LibTorch's
  // per-op dispatch (a batch-1 forward pays several microseconds per op). It must agree with
  // forward() in the network's current mode to float precision and give the same argmax, draw
  // from LibTorch's generator what forward() would (e.g. dropout masks in training mode), and
  // return false whenever it cannot; the engine then calls forward().
  virtual bool act(std::span<const float> /*observation*/, std::span<float> /*q_values*/) { return false; }

  // Optional, for parameter noise (noisy nets): draw new noise from LibTorch's generator, kept
  // until the next draw; or drop it (the mean weights). The trainer draws before each acting step
  // and, for the online and the target network, before each gradient step; greedy evaluation
  // drops it. Networks without noise draw nothing.
  virtual void resample_noise() {}
  virtual void clear_noise() {}
};

using NetworkFactory = Factory<std::shared_ptr<QNetwork>, NetworkContext>;

// A manifest entry for network class Net (Net(const ConfigView&, const NetworkContext&)).
template <class Net>
constexpr rle_component network(const char* name, const char* version, const char* description) {
  return component<std::shared_ptr<QNetwork>, Net, NetworkContext>(Kind::network, name, version, description);
}

}  // namespace rle

static_assert(std::string_view(RLE_TORCH_VERSION) ==
                  RLE_STRINGIFY(TORCH_VERSION_MAJOR) "." RLE_STRINGIFY(TORCH_VERSION_MINOR),
              "this LibTorch is not the one the rle SDK was built against");
