// The paper's DQN baseline: Linear(obs, 256) - ReLU - Linear(256, 256) - ReLU - Linear(256, n),
// and its Rainbow variants (dueling streams, noisy layers: rle/kernels/q_head.hpp). Layers are
// named fc1, fc2, ... as in the paper's PyTorch code, so state_dicts load by name.
#include "rle/kernels/q_head.hpp"
#include "rle/network.hpp"

namespace {

class Mlp final : public rle::QNetwork {
 public:
  static rle::Keys keys() {
    rle::Keys keys{rle::Key("hidden_sizes", rle::IntList{256, 256}, "widths of the hidden ReLU layers").min(1)};
    for (auto& key : rle::inference::HeadOptions::keys()) keys.push_back(key);
    return keys;
  }

  Mlp(const rle::ConfigView& config, const rle::NetworkContext& context)
      : head_(*this, context.observation_size, context.n_actions,
              rle::inference::HeadOptions::from(config, "hidden_sizes")) {}

  torch::Tensor forward(torch::Tensor x) override { return head_.forward(x); }

  // The same layers on one observation, no dispatch: no dropout, so valid in either mode.
  bool act(std::span<const float> observation, std::span<float> q_values) override {
    head_.act({observation.begin(), observation.end()}, q_values);
    return true;
  }

  void resample_noise() override { head_.resample_noise(); }
  void clear_noise() override { head_.clear_noise(); }

 private:
  rle::inference::QHead head_;
};

}  // namespace

RLE_PLUGIN("mlp", "1.6.0",
           rle::network<Mlp>("mlp", "1.6.0", "the paper's DQN baseline: an MLP with ReLU hidden layers (256, 256)"))
