// The paper's Transformer Q-Network (TQN): a transformer encoder-decoder as the first layer of a
// DQN. The minibatch [B, obs] is ONE sequence of length B, so attention runs across the B
// observations of the batch (at acting time B = 1):
//   memory = encoder(x);  y = decoder(x, memory);  Q = fc3(relu(fc2(relu(fc1(y)))))
// d_model is the observation size (no embedding, no positional encoding), as in the paper.
// Module names follow PyTorch's (encoder.layers.0.self_attn.in_proj_weight, ..., fc1.weight),
// so a PyTorch state_dict loads by name.
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/transformercoder.h>
#include <torch/nn/modules/transformerlayer.h>

#include "rle/network.hpp"

namespace {

class Tqn final : public rle::QNetwork {
 public:
  static rle::Keys keys() {
    return {
        rle::Key("encoder_layers", std::int64_t{2}, "transformer encoder layers").min(1),
        rle::Key("decoder_layers", std::int64_t{2}, "transformer decoder layers").min(1),
        rle::Key("heads", std::int64_t{0}, "attention heads; 0: the observation size (the paper); must divide it").min(0),
        rle::Key("dim_feedforward", std::int64_t{256}, "width of each transformer layer's feed-forward block").min(1),
        rle::Key("dropout", 0.1, "dropout inside the transformer layers").min(0).max(1),
        rle::Key("hidden_sizes", rle::IntList{128, 256}, "widths of the ReLU head after the decoder").min(1),
    };
  }

  Tqn(const rle::ConfigView& config, const rle::NetworkContext& context) {
    const std::int64_t d_model = context.observation_size;
    const std::int64_t heads = config.get_int("heads") == 0 ? d_model : config.get_int("heads");
    if (d_model % heads != 0)
      throw rle::ConfigError("network.heads", "network.heads = " + std::to_string(heads) +
                                                  " must divide the observation size " + std::to_string(d_model));
    const auto ff = config.get_int("dim_feedforward");
    const auto dropout = config.get_double("dropout");
    encoder_ = register_module(
        "encoder", torch::nn::TransformerEncoder(torch::nn::TransformerEncoderOptions(
                                                     torch::nn::TransformerEncoderLayerOptions(d_model, heads)
                                                         .dim_feedforward(ff)
                                                         .dropout(dropout),
                                                     config.get_int("encoder_layers"))));
    decoder_ = register_module(
        "decoder", torch::nn::TransformerDecoder(torch::nn::TransformerDecoderOptions(
                                                     torch::nn::TransformerDecoderLayerOptions(d_model, heads)
                                                         .dim_feedforward(ff)
                                                         .dropout(dropout),
                                                     config.get_int("decoder_layers"))));
    std::int64_t in = d_model;
    for (std::int64_t width : config.get_ints("hidden_sizes")) {
      head_.push_back(register_module("fc" + std::to_string(head_.size() + 1), torch::nn::Linear(in, width)));
      in = width;
    }
    head_.push_back(register_module("fc" + std::to_string(head_.size() + 1), torch::nn::Linear(in, context.n_actions)));
  }

  torch::Tensor forward(torch::Tensor x) override {
    // LibTorch's transformers are sequence-first: [B, obs] -> [S = B, N = 1, E = obs].
    auto sequence = x.unsqueeze(1);
    auto memory = encoder_->forward(sequence);
    auto y = decoder_->forward(sequence, memory).squeeze(1);
    for (std::size_t i = 0; i + 1 < head_.size(); ++i) y = torch::relu(head_[i]->forward(y));
    return head_.back()->forward(y);
  }

 private:
  torch::nn::TransformerEncoder encoder_{nullptr};
  torch::nn::TransformerDecoder decoder_{nullptr};
  std::vector<torch::nn::Linear> head_;
};

}  // namespace

RLE_PLUGIN("tqn", "1.0.0",
           rle::network<Tqn>("tqn", "1.0.0",
                             "the paper's Transformer Q-Network: encoder-decoder over the minibatch, then a ReLU head"))
