// The paper's DQN baseline: Linear(obs, 256) - ReLU - Linear(256, 256) - ReLU - Linear(256, n).
// Layers are named fc1, fc2, ... as in the paper's PyTorch code, so state_dicts load by name.
#include <torch/nn/modules/linear.h>

#include "rle/kernels/inference.hpp"
#include "rle/network.hpp"

namespace {

class Mlp final : public rle::QNetwork {
 public:
  static rle::Keys keys() {
    return {rle::Key("hidden_sizes", rle::IntList{256, 256}, "widths of the hidden ReLU layers").min(1)};
  }

  Mlp(const rle::ConfigView& config, const rle::NetworkContext& context) {
    std::int64_t in = context.observation_size;
    for (std::int64_t width : config.get_ints("hidden_sizes")) {
      layers_.push_back(register_module("fc" + std::to_string(layers_.size() + 1), torch::nn::Linear(in, width)));
      in = width;
    }
    layers_.push_back(
        register_module("fc" + std::to_string(layers_.size() + 1), torch::nn::Linear(in, context.n_actions)));
  }

  torch::Tensor forward(torch::Tensor x) override { return rle::inference::relu_stack(layers_, x); }

  // The same layers on one observation, no dispatch: no dropout, so valid in either mode.
  bool act(std::span<const float> observation, std::span<float> q_values) override {
    rle::inference::relu_stack(layers_, {observation.begin(), observation.end()}, q_values);
    return true;
  }

 private:
  std::vector<torch::nn::Linear> layers_;
};

}  // namespace

RLE_PLUGIN("mlp", "1.3.0",
           rle::network<Mlp>("mlp", "1.3.0", "the paper's DQN baseline: an MLP with ReLU hidden layers (256, 256)"))
