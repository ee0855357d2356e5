// The paper's Transformer Q-Network (TQN): a transformer encoder-decoder as the first layer of a
// DQN. The minibatch [B, obs] is ONE sequence of length B, so attention runs across the B
// observations of the batch (at acting time B = 1):
//   memory = encoder(x);  y = decoder(x, memory);  Q = fc3(relu(fc2(relu(fc1(y)))))
// d_model is the observation size (no embedding, no positional encoding), as in the paper. The
// layers are PyTorch's nn.TransformerEncoderLayer / DecoderLayer (post-norm, ReLU, layer-norm eps
// 1e-5) written out here, with PyTorch's parameter names (encoder.layers.0.self_attn.in_proj_weight,
// ..., fc1.weight), so a PyTorch state_dict loads by name. Written out rather than LibTorch's own
// modules for speed. Dropout: LibTorch 1.13 draws masks element by element from its generator
// (about 12 of the 18 ms of a training step here); this draws one seed per mask from the same
// generator and expands it with a counter-based hash, so runs stay reproducible and resumable
// through the engine's checkpoint of that generator. Attention: over a minibatch of 128 with
// head size 1 it is many small ops on [heads, 128, 128] tensors, so it is one hand-written
// kernel with its backward pass, and so are each add & norm and the feed-forward block, and each
// whole layer is one autograd node over them (`fused`, in kernels.hpp; the op-by-op form here
// stays as the reference).
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/init.h>

#include <cmath>
#include <optional>
#include <vector>

#include "kernels.hpp"
#include "rle/kernels/inference.hpp"
#include "rle/network.hpp"

namespace {

using rle::inference::linear_rows;
using tqn::fast_dropout;

// Dropout on a sequence of one token (the fast path): draws each mask at the point where forward()
// draws it, when active.
struct TokenDropout {
  double p;
  // The next mask's values (scale or 0) of its first n elements; none when inactive.
  std::vector<float> values(std::size_t n) const {
    if (p == 0) return {};
    std::vector<float> out(n);
    tqn::kernels().mask_values(tqn::DropoutMask::draw(p), 0, static_cast<std::int64_t>(n), out.data());
    return out;
  }
  void apply(std::vector<double>& x) const {
    const auto mask = values(x.size());
    for (std::size_t j = 0; j < mask.size(); ++j) x[j] *= mask[j];
  }
};

// nn.MultiheadAttention for one sequence [S, E], packed in_proj as in PyTorch.
class AttentionImpl : public torch::nn::Module {
 public:
  AttentionImpl(std::int64_t embed, std::int64_t heads, double dropout_p)
      : embed_(embed), heads_(heads), p_(dropout_p) {
    in_proj_weight = register_parameter("in_proj_weight", torch::empty({3 * embed, embed}));
    in_proj_bias = register_parameter("in_proj_bias", torch::zeros({3 * embed}));
    out_proj = register_module("out_proj", torch::nn::Linear(embed, embed));
    torch::nn::init::xavier_uniform_(in_proj_weight);
    torch::nn::init::zeros_(out_proj->bias);
  }

  torch::Tensor forward(const torch::Tensor& query, const torch::Tensor& memory, bool self) {
    const auto S = query.size(0), L = memory.size(0), D = embed_ / heads_;
    torch::Tensor q, k, v;
    if (self) {
      auto qkv = linear_rows(query, in_proj_weight, in_proj_bias).chunk(3, -1);
      q = qkv[0], k = qkv[1], v = qkv[2];
    } else {
      q = linear_rows(query, in_proj_weight.narrow(0, 0, embed_), in_proj_bias.narrow(0, 0, embed_));
      auto kv = linear_rows(memory, in_proj_weight.narrow(0, embed_, 2 * embed_), in_proj_bias.narrow(0, embed_, 2 * embed_))
                    .chunk(2, -1);
      k = kv[0], v = kv[1];
    }
    q = q.reshape({S, heads_, D}).transpose(0, 1) / std::sqrt(static_cast<double>(D));
    k = k.reshape({L, heads_, D}).transpose(0, 1);
    v = v.reshape({L, heads_, D}).transpose(0, 1);
    auto weights = fast_dropout(torch::softmax(torch::bmm(q, k.transpose(1, 2)), -1), p_, is_training());
    return out_proj->forward(torch::bmm(weights, v).transpose(0, 1).reshape({S, embed_}));
  }

  // Attention over a single key: each head's softmax weight is exactly 1 (or, under dropout,
  // what the mask makes of it, element h of the weights [heads, 1, 1]), so the output is
  // out_proj(weight_h v_proj(key)) whatever the query.
  std::vector<double> single_key(const std::vector<double>& key, const TokenDropout& dropout) {
    std::vector<double> v, out;
    rle::inference::linear(in_proj_weight, in_proj_bias, key, v, 2 * embed_, embed_);
    const auto mask = dropout.values(static_cast<std::size_t>(heads_));
    if (!mask.empty())
      for (std::size_t c = 0; c < v.size(); ++c) v[c] *= mask[c / static_cast<std::size_t>(embed_ / heads_)];
    rle::inference::linear(out_proj->weight, out_proj->bias, v, out);
    return out;
  }

  std::int64_t heads() const { return heads_; }

  torch::Tensor in_proj_weight, in_proj_bias;
  torch::nn::Linear out_proj{nullptr};

 private:
  std::int64_t embed_, heads_;
  double p_;
};
TORCH_MODULE(Attention);

struct LayerOptions {
  std::int64_t d_model, heads, feedforward;
  double dropout;
  bool fused;
};

// nn.TransformerEncoderLayer (post-norm) and nn.TransformerDecoderLayer, PyTorch's names.
class LayerImpl : public torch::nn::Module {
 public:
  LayerImpl(const LayerOptions& o, bool decoder) : p_(o.dropout), fused_(o.fused) {
    self_attn = register_module("self_attn", Attention(o.d_model, o.heads, o.dropout));
    if (decoder) multihead_attn = register_module("multihead_attn", Attention(o.d_model, o.heads, o.dropout));
    linear1 = register_module("linear1", torch::nn::Linear(o.d_model, o.feedforward));
    linear2 = register_module("linear2", torch::nn::Linear(o.feedforward, o.d_model));
    const auto norm = torch::nn::LayerNormOptions({o.d_model}).eps(1e-5);
    norm1 = register_module("norm1", torch::nn::LayerNorm(norm));
    norm2 = register_module("norm2", torch::nn::LayerNorm(norm));
    if (decoder) norm3 = register_module("norm3", torch::nn::LayerNorm(norm));
  }

  torch::Tensor forward(torch::Tensor x, const torch::Tensor& memory) {
    const bool training = is_training();
    if (fused_) return fused(x, memory, training ? p_ : 0.0);
    // norm(x + dropout(r))
    auto add_norm = [&](const torch::Tensor& r, torch::nn::LayerNorm& norm) {
      return norm->forward(x + fast_dropout(r, p_, training));
    };
    x = add_norm(self_attn->forward(x, x, true), norm1);
    auto* last = &norm2;
    if (multihead_attn) {
      x = add_norm(multihead_attn->forward(x, memory, false), norm2);
      last = &norm3;
    }
    return add_norm(linear2->forward(fast_dropout(torch::relu(linear1->forward(x)), p_, training)), *last);
  }

  // The same through tqn::Layer: one graph node, or no graph at all without autograd.
  torch::Tensor fused(const torch::Tensor& x, const torch::Tensor& memory, double p) {
    tqn::LayerParams params;
    auto attention = [&](Attention& a, torch::nn::LayerNorm& norm) {
      params.attentions.push_back(
          {a->in_proj_weight, a->in_proj_bias, a->out_proj->weight, a->out_proj->bias, norm->weight, norm->bias});
    };
    attention(self_attn, norm1);
    if (multihead_attn) attention(multihead_attn, norm2);
    const auto& last = multihead_attn ? norm3 : norm2;
    params.feed_forward = {linear1->weight, linear1->bias, linear2->weight, linear2->bias, last->weight, last->bias};
    const std::int64_t heads = self_attn->heads();
    if (!torch::GradMode::is_enabled()) return tqn::Layer::run(x, memory, params, heads, p, nullptr);
    return tqn::Layer::apply(x, multihead_attn ? c10::optional<torch::Tensor>(memory) : c10::nullopt,
                             torch::TensorList(params.flat()), heads, p);
  }

  // forward() for a sequence of one token, with its dropout masks when in training mode.
  std::vector<double> act(std::vector<double> x, const std::vector<double>& memory) {
    using namespace rle::inference;
    const TokenDropout dropout{is_training() ? p_ : 0.0};
    auto add_norm = [&](std::vector<double> residual, torch::nn::LayerNorm& norm) {
      dropout.apply(residual);
      for (std::size_t i = 0; i < x.size(); ++i) x[i] += residual[i];
      layer_norm(x, norm->weight, norm->bias, 1e-5);
    };
    add_norm(self_attn->single_key(x, dropout), norm1);
    auto* last = &norm2;
    if (multihead_attn) {
      add_norm(multihead_attn->single_key(memory, dropout), norm2);
      last = &norm3;
    }
    std::vector<double> hidden, ff;
    linear(linear1->weight, linear1->bias, x, hidden);
    relu(hidden);
    dropout.apply(hidden);
    linear(linear2->weight, linear2->bias, hidden, ff);
    add_norm(ff, *last);
    return x;
  }

  Attention self_attn{nullptr}, multihead_attn{nullptr};
  torch::nn::Linear linear1{nullptr}, linear2{nullptr};
  torch::nn::LayerNorm norm1{nullptr}, norm2{nullptr}, norm3{nullptr};

 private:
  double p_;
  bool fused_;
};
TORCH_MODULE(Layer);

// nn.TransformerEncoder / nn.TransformerDecoder: `layers` deep copies of one layer (PyTorch's
// _get_clones), no final norm.
class StackImpl : public torch::nn::Module {
 public:
  StackImpl(const LayerOptions& o, bool decoder, std::int64_t count) {
    layers = register_module("layers", torch::nn::ModuleList());
    Layer first(o, decoder);
    for (std::int64_t i = 0; i < count; ++i) {
      Layer layer(o, decoder);
      torch::NoGradGuard no_grad;
      auto src = first->parameters(), dst = layer->parameters();
      for (std::size_t j = 0; j < src.size(); ++j) dst[j].copy_(src[j]);
      layers->push_back(layer);
    }
  }
  torch::Tensor forward(torch::Tensor x, const torch::Tensor& memory) {
    for (const auto& layer : *layers) x = layer->as<LayerImpl>()->forward(x, memory.defined() ? memory : x);
    return x;
  }
  std::vector<double> act(std::vector<double> x, const std::vector<double>& memory) {
    for (const auto& layer : *layers) x = layer->as<LayerImpl>()->act(x, memory);
    return x;
  }
  torch::nn::ModuleList layers{nullptr};
};
TORCH_MODULE(Stack);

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
        rle::Key("fused", true,
                 "attention, each dropout + residual + layer norm, and the feed-forward blocks as hand-written "
                 "kernels with their backward passes rather than LibTorch's ops: the same function, equal up to "
                 "float rounding, faster"),
    };
  }

  Tqn(const rle::ConfigView& config, const rle::NetworkContext& context) {
    const std::int64_t d_model = context.observation_size;
    const std::int64_t heads = config.get_int("heads") == 0 ? d_model : config.get_int("heads");
    if (d_model % heads != 0)
      throw rle::ConfigError("network.heads", "network.heads = " + std::to_string(heads) +
                                                  " must divide the observation size " + std::to_string(d_model));
    const LayerOptions layer{d_model, heads, config.get_int("dim_feedforward"), config.get_double("dropout"),
                             config.get_bool("fused")};
    dropout_ = layer.dropout;
    encoder_ = register_module("encoder", Stack(layer, false, config.get_int("encoder_layers")));
    decoder_ = register_module("decoder", Stack(layer, true, config.get_int("decoder_layers")));
    std::int64_t in = d_model;
    for (std::int64_t width : config.get_ints("hidden_sizes")) {
      head_.push_back(register_module("fc" + std::to_string(head_.size() + 1), torch::nn::Linear(in, width)));
      in = width;
    }
    head_.push_back(register_module("fc" + std::to_string(head_.size() + 1), torch::nn::Linear(in, context.n_actions)));
  }

  // Acting: a sequence of one token, where every attention has a single key. In training mode it
  // draws forward()'s dropout masks (fused or not: both draw one seed per mask, in the same order,
  // below p = 1, where the op-by-op form draws none).
  bool act(std::span<const float> observation, std::span<float> q_values) override {
    if (is_training() && dropout_ >= 1) return false;
    const std::vector<double> x(observation.begin(), observation.end());
    rle::inference::relu_stack(head_, decoder_->act(x, encoder_->act(x, {})), q_values);
    return true;
  }

  // [B, obs] is one sequence of B tokens.
  torch::Tensor forward(torch::Tensor x) override {
    auto memory = encoder_->forward(x, {});
    return rle::inference::relu_stack(head_, decoder_->forward(x, memory));
  }

 private:
  Stack encoder_{nullptr}, decoder_{nullptr};
  std::vector<torch::nn::Linear> head_;
  double dropout_ = 0;
};

}  // namespace

RLE_PLUGIN("tqn", "1.11.0",
           rle::network<Tqn>("tqn", "1.11.0",
                             "the paper's Transformer Q-Network: encoder-decoder over the minibatch, then a ReLU head"))
