// A template network plugin: SB3's DQN QNetwork, an MLP with two hidden ReLU layers,
//   Q(s, .) = W3 relu(W2 relu(W1 s + b1) + b2) + b3,
// from observations [B, observation_size] to Q-values [B, n_actions]. Copy this file to start your
// own network; it needs LibTorch (TORCH in rle_add_plugin), which only network plugins link.
#include <torch/nn/modules/linear.h>

#include "rle/network.hpp"

namespace {

class MyNetwork final : public rle::QNetwork {
 public:
  static rle::Keys keys() {
    return {rle::Key("hidden_size", std::int64_t{64}, "width of both hidden ReLU layers").min(1)};
  }

  // The engine builds the online and the target network with this constructor and copies one into
  // the other by name, so every layer is registered (fc1, fc2, fc3, as PyTorch would name them).
  MyNetwork(const rle::ConfigView& config, const rle::NetworkContext& context)
      : fc1_(register_module("fc1", torch::nn::Linear(context.observation_size, config.get_int("hidden_size")))),
        fc2_(register_module("fc2", torch::nn::Linear(config.get_int("hidden_size"), config.get_int("hidden_size")))),
        fc3_(register_module("fc3", torch::nn::Linear(config.get_int("hidden_size"), context.n_actions))) {}

  torch::Tensor forward(torch::Tensor s) override { return fc3_(torch::relu(fc2_(torch::relu(fc1_(s))))); }

  // No act() fast path: the default returns false and the engine acts with forward(). A network
  // that overrides act() must give forward()'s Q-values (and argmax) for one observation.

 private:
  torch::nn::Linear fc1_, fc2_, fc3_;
};

}  // namespace

// The entry point: plugin name and version, then one entry per component it provides.
RLE_PLUGIN("my_network", "0.1.0",
           rle::network<MyNetwork>("my_network", "0.1.0",
                                   "SB3's DQN MLP: two hidden ReLU layers (rle plugin template)"))
