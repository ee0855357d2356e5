// The paper's Transformer Q-Network (TQN): a transformer encoder-decoder as the first layer of a
// DQN. The minibatch [B, obs] is ONE sequence of length B, so attention runs across the B
// observations of the batch (at acting time B = 1):
//   memory = encoder(x);  y = decoder(x, memory);  Q = fc3(relu(fc2(relu(fc1(y)))))
// d_model is the observation size (no embedding, no positional encoding), as in the paper. The
// layers are PyTorch's nn.TransformerEncoderLayer / DecoderLayer (post-norm, ReLU, layer-norm eps
// 1e-5) written out here, with PyTorch's parameter names (encoder.layers.0.self_attn.in_proj_weight,
// ..., fc1.weight), so a PyTorch state_dict loads by name.
//
// The design's switches are keys, each defaulting to the paper's choice: what the attention runs
// over (the minibatch; each sample alone; a sample's features as tokens), an embedding of the
// tokens, positional encodings, pre-norm layers, encoder-only or decoder-only stacks and layers
// that share their parameters.
//
// Written out rather than LibTorch's own modules for speed. Dropout: LibTorch 1.13 draws masks
// element by element from its generator; this draws one seed per mask from the same generator and
// expands it with a counter-based hash, so runs stay reproducible and resumable through the
// engine's checkpoint of that generator. Attention over a minibatch of 128 with head size 1, or over
// 128 samples' few features, is many small ops on small tensors, so each attention is one
// hand-written kernel with its backward pass (over the minibatch as one sequence, or over many
// short sequences at once), and so are each add & norm and the feed-forward block, and each whole
// layer is one autograd node over them (`fused`, kernels.hpp), post-norm or pre-norm; the op-by-op
// form here is the reference they are tested against.
#include <torch/nn/init.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>

#include <cmath>
#include <optional>
#include <vector>

#include "kernels.hpp"
#include "rle/kernels/inference.hpp"
#include "rle/kernels/q_head.hpp"
#include "rle/network.hpp"

namespace {

using rle::inference::linear_rows;
using tqn::fast_dropout;

// What a sequence is made of: the minibatch's observations (the paper), one observation alone, or
// one observation's features.
enum class AttendOver { batch, sample, features };

// Built field by field (designated initialisers): no two of the same type can swap unseen.
struct Options {
  std::int64_t d_model = 0;
  std::int64_t heads = 0;
  std::int64_t feedforward = 0;
  std::int64_t encoder_layers = 0;
  std::int64_t decoder_layers = 0;
  std::int64_t max_positions = 0;
  double dropout = 0;
  AttendOver attend_over = AttendOver::batch;
  std::string positions;  // "none", "sinusoidal" or "learned"
  bool embedding = false;
  bool norm_first = false;
  bool share_layers = false;
  bool fused = false;
};

// One sequence's tokens in double, each d_model (or a block's width) wide: the acting fast path's.
using Tokens = std::vector<std::vector<double>>;

// Dropout on one sequence (the fast path): draws each mask at the point where forward() draws it,
// when active.
struct TokenDropout {
  double p;
  // The next mask's values (scale or 0) of its first n elements; none when inactive.
  std::vector<float> values(std::size_t n) const {
    if (p == 0) return {};
    std::vector<float> out(n);
    tqn::kernels().mask_values(tqn::DropoutMask::draw(p), 0, static_cast<std::int64_t>(n), out.data());
    return out;
  }
  // The next mask on the tokens, element (t, c) at t * width + c as forward()'s [1, S, width].
  void apply(Tokens& x) const {
    const auto mask = values(x.size() * x[0].size());
    for (std::size_t j = 0; j < mask.size(); ++j) x[j / x[0].size()][j % x[0].size()] *= mask[j];
  }
};

// Each token through the linear layer.
Tokens linear_tokens(const torch::Tensor& weight, const torch::Tensor& bias, const Tokens& x, std::int64_t first = 0,
                     std::int64_t count = -1) {
  Tokens out(x.size());
  for (std::size_t t = 0; t < x.size(); ++t) rle::inference::linear(weight, bias, x[t], out[t], first, count);
  return out;
}

// x W^T + b for x [..., in].
torch::Tensor affine(const torch::Tensor& x, const torch::Tensor& weight, const torch::Tensor& bias) {
  if (x.dim() == 2) return linear_rows(x, weight, bias);
  auto sizes = x.sizes().vec();
  sizes.back() = weight.size(0);
  return linear_rows(x.reshape({-1, x.size(-1)}), weight, bias).reshape(sizes);
}

// nn.MultiheadAttention (batch_first) for N sequences [N, S, E] of queries over [N, L, E], packed
// in_proj as in PyTorch.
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
    const auto N = query.size(0), S = query.size(1), L = memory.size(1), D = embed_ / heads_;
    torch::Tensor q, k, v;
    if (self) {
      auto qkv = affine(query, in_proj_weight, in_proj_bias).chunk(3, -1);
      q = qkv[0];
      k = qkv[1];
      v = qkv[2];
    } else {
      q = affine(query, in_proj_weight.narrow(0, 0, embed_), in_proj_bias.narrow(0, 0, embed_));
      auto kv = affine(memory, in_proj_weight.narrow(0, embed_, 2 * embed_), in_proj_bias.narrow(0, embed_, 2 * embed_))
                    .chunk(2, -1);
      k = kv[0];
      v = kv[1];
    }
    // [N, T, E] -> [N heads, T, D]
    auto split = [&](const torch::Tensor& t, std::int64_t T) {
      return t.reshape({N, T, heads_, D}).transpose(1, 2).reshape({N * heads_, T, D});
    };
    q = split(q, S) / std::sqrt(static_cast<double>(D)), k = split(k, L), v = split(v, L);
    auto weights = fast_dropout(torch::softmax(torch::bmm(q, k.transpose(1, 2)), -1), p_, is_training());
    return out_proj->forward(torch::bmm(weights, v).reshape({N, heads_, S, D}).transpose(1, 2).reshape({N, S, embed_}));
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

  // forward() for one sequence of queries over `keys` (in double, its dropout mask drawn when
  // active): a single key as above, else softmax(q k^T / sqrt(D)) v per head, the mask's element
  // (h, i, j) at (h S + i) L + j as forward()'s [heads, S, L] weights.
  Tokens act(const Tokens& queries, const Tokens& keys, const TokenDropout& dropout) {
    if (keys.size() == 1) return Tokens(queries.size(), single_key(keys[0], dropout));
    const std::size_t S = queries.size(), L = keys.size(), H = static_cast<std::size_t>(heads_),
                      D = static_cast<std::size_t>(embed_ / heads_);
    const auto q = linear_tokens(in_proj_weight, in_proj_bias, queries, 0, embed_);
    const auto k = linear_tokens(in_proj_weight, in_proj_bias, keys, embed_, embed_);
    const auto v = linear_tokens(in_proj_weight, in_proj_bias, keys, 2 * embed_, embed_);
    const auto mask = dropout.values(H * S * L);
    const double root = std::sqrt(static_cast<double>(D));
    Tokens attended(S, std::vector<double>(static_cast<std::size_t>(embed_), 0.0));
    std::vector<double> weights(L);
    for (std::size_t h = 0; h < H; ++h)
      for (std::size_t i = 0; i < S; ++i) {
        double top = -INFINITY, sum = 0;
        for (std::size_t j = 0; j < L; ++j) {
          double score = 0;
          for (std::size_t c = h * D; c < (h + 1) * D; ++c) score += q[i][c] / root * k[j][c];
          weights[j] = score;
          top = std::max(top, score);
        }
        for (auto& w : weights) sum += w = std::exp(w - top);
        for (std::size_t j = 0; j < L; ++j) {
          const double w = weights[j] / sum * (mask.empty() ? 1.0f : mask[(h * S + i) * L + j]);
          for (std::size_t c = h * D; c < (h + 1) * D; ++c) attended[i][c] += w * v[j][c];
        }
      }
    return linear_tokens(out_proj->weight, out_proj->bias, attended);
  }

  std::int64_t heads() const { return heads_; }

  torch::Tensor in_proj_weight, in_proj_bias;
  torch::nn::Linear out_proj{nullptr};

 private:
  std::int64_t embed_, heads_;
  double p_;
};
TORCH_MODULE(Attention);

// nn.TransformerEncoderLayer and nn.TransformerDecoderLayer, post-norm or (norm_first) pre-norm,
// PyTorch's names. Sequences are [N, S, E].
class LayerImpl : public torch::nn::Module {
 public:
  LayerImpl(const Options& o, bool decoder)
      : p_(o.dropout), norm_first_(o.norm_first), over_batch_(o.attend_over == AttendOver::batch), fused_(o.fused) {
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
    auto drop = [&](const torch::Tensor& r) { return fast_dropout(r, p_, training); };
    auto feed_forward = [&](const torch::Tensor& h) {
      return linear2->forward(drop(torch::relu(linear1->forward(h))));
    };
    auto& last = multihead_attn ? norm3 : norm2;
    if (norm_first_) {  // x + block(norm(x))
      auto h = norm1->forward(x);
      x = x + drop(self_attn->forward(h, h, true));
      if (multihead_attn) x = x + drop(multihead_attn->forward(norm2->forward(x), memory, false));
      return x + drop(feed_forward(last->forward(x)));
    }
    // norm(x + block(x))
    x = norm1->forward(x + drop(self_attn->forward(x, x, true)));
    if (multihead_attn) x = norm2->forward(x + drop(multihead_attn->forward(x, memory, false)));
    return last->forward(x + drop(feed_forward(x)));
  }

  // The same through tqn::Layer, the sequences' tokens as rows [N S, E] (over the minibatch, N = 1):
  // one graph node, or no graph at all without autograd.
  torch::Tensor fused(const torch::Tensor& sequences, const torch::Tensor& memory_sequences, double p) {
    const auto N = sequences.size(0), S = sequences.size(1), E = sequences.size(2);
    const auto x = sequences.reshape({N * S, E}), memory = memory_sequences.reshape({-1, E});
    tqn::LayerParams params;
    auto attention = [&](Attention& a, torch::nn::LayerNorm& norm) {
      params.attentions.push_back({.in_proj_weight = a->in_proj_weight,
                                   .in_proj_bias = a->in_proj_bias,
                                   .out_proj_weight = a->out_proj->weight,
                                   .out_proj_bias = a->out_proj->bias,
                                   .norm_weight = norm->weight,
                                   .norm_bias = norm->bias});
    };
    attention(self_attn, norm1);
    if (multihead_attn) attention(multihead_attn, norm2);
    const auto& last = multihead_attn ? norm3 : norm2;
    params.feed_forward = {.linear1_weight = linear1->weight,
                           .linear1_bias = linear1->bias,
                           .linear2_weight = linear2->weight,
                           .linear2_bias = linear2->bias,
                           .norm_weight = last->weight,
                           .norm_bias = last->bias};
    const tqn::LayerForm form{.heads = self_attn->heads(), .sequences = over_batch_ ? 0 : N, .norm_first = norm_first_};
    const auto y = torch::GradMode::is_enabled()
                       ? tqn::Layer::apply(x, multihead_attn ? c10::optional<torch::Tensor>(memory) : c10::nullopt,
                                           torch::TensorList(params.flat()), form, p)
                       : tqn::Layer::run(x, memory, params, form, p, nullptr);
    return y.reshape({N, S, E});
  }

  // forward() for one sequence in double, with its dropout masks when in training mode.
  Tokens act(Tokens x, const Tokens& memory) {
    using namespace rle::inference;
    const TokenDropout dropout{is_training() ? p_ : 0.0};
    // A block's output r, after dropout, added to x; then x normalized (post-norm).
    auto add = [&](Tokens r, torch::nn::LayerNorm* norm) {
      dropout.apply(r);
      for (std::size_t t = 0; t < x.size(); ++t) {
        for (std::size_t i = 0; i < x[t].size(); ++i) x[t][i] += r[t][i];
        if (norm) layer_norm(x[t], (*norm)->weight, (*norm)->bias, 1e-5);
      }
    };
    // A block's input: x, or x normalized (pre-norm).
    auto input = [&](torch::nn::LayerNorm& norm) {
      auto h = x;
      if (norm_first_)
        for (auto& token : h) layer_norm(token, norm->weight, norm->bias, 1e-5);
      return h;
    };
    auto after = [&](torch::nn::LayerNorm& norm) { return norm_first_ ? nullptr : &norm; };
    const auto self = input(norm1);
    add(self_attn->act(self, self, dropout), after(norm1));
    auto& last = multihead_attn ? norm3 : norm2;
    if (multihead_attn) add(multihead_attn->act(input(norm2), memory, dropout), after(norm2));
    auto hidden = linear_tokens(linear1->weight, linear1->bias, input(last));
    for (auto& token : hidden) relu(token);
    dropout.apply(hidden);
    add(linear_tokens(linear2->weight, linear2->bias, hidden), after(last));
    return x;
  }

  Attention self_attn{nullptr}, multihead_attn{nullptr};
  torch::nn::Linear linear1{nullptr}, linear2{nullptr};
  torch::nn::LayerNorm norm1{nullptr}, norm2{nullptr}, norm3{nullptr};

 private:
  double p_;
  bool norm_first_, over_batch_, fused_;
};
TORCH_MODULE(Layer);

// nn.TransformerEncoder / nn.TransformerDecoder: `count` layers, no final norm. As PyTorch's
// _get_clones, every layer starts as a copy of one; with share_layers, that one layer is applied
// `count` times (the paper's text says its layers share parameters; its code does not).
class StackImpl : public torch::nn::Module {
 public:
  StackImpl(const Options& o, bool decoder, std::int64_t count) : count_(count) {
    layers = register_module("layers", torch::nn::ModuleList());
    if (count == 0) return;
    Layer first(o, decoder);
    if (o.share_layers) {
      layers->push_back(first);
      return;
    }
    for (std::int64_t i = 0; i < count; ++i) {
      Layer layer(o, decoder);
      torch::NoGradGuard no_grad;
      auto src = first->parameters(), dst = layer->parameters();
      for (std::size_t j = 0; j < src.size(); ++j) dst[j].copy_(src[j]);
      layers->push_back(layer);
    }
  }
  bool empty() const { return count_ == 0; }
  torch::Tensor forward(torch::Tensor x, const torch::Tensor& memory) {
    for (std::int64_t i = 0; i < count_; ++i) x = layer(i).forward(x, memory.defined() ? memory : x);
    return x;
  }
  Tokens act(Tokens x, const Tokens& memory) {
    for (std::int64_t i = 0; i < count_; ++i) x = layer(i).act(x, memory.empty() ? x : memory);
    return x;
  }
  torch::nn::ModuleList layers{nullptr};

 private:
  LayerImpl& layer(std::int64_t i) { return *layers[static_cast<std::size_t>(i) % layers->size()]->as<LayerImpl>(); }
  std::int64_t count_;
};
TORCH_MODULE(Stack);

// Positional encodings added to a sequence's tokens: the transformer paper's sinusoids
// (PE[t, 2i] = sin(t / 10000^(2i / d)), PE[t, 2i + 1] = cos(...), as PyTorch's tutorial computes
// them) or learned ones (`positional.weight`, nn.Embedding's initialisation), for positions
// 0 .. max_positions - 1.
class PositionsImpl : public torch::nn::Module {
 public:
  PositionsImpl(const std::string& kind, std::int64_t max_positions, std::int64_t d_model) {
    if (kind == "learned") {
      table_ = register_parameter("weight", torch::randn({max_positions, d_model}));
      return;
    }
    const auto position = torch::arange(max_positions, torch::kFloat32).unsqueeze(1);
    const auto rate = torch::exp(torch::arange(0, d_model, 2, torch::kFloat32) * (-std::log(10000.0) / d_model));
    table_ = torch::zeros({max_positions, d_model});
    table_.slice(1, 0, d_model, 2).copy_(torch::sin(position * rate));
    table_.slice(1, 1, d_model, 2).copy_(torch::cos(position * rate.slice(0, 0, d_model / 2)));
  }
  // The encodings of positions 0 .. count - 1.
  torch::Tensor first(std::int64_t count) const {
    if (count > table_.size(0))
      throw rle::Error("tqn: a sequence of " + std::to_string(count) +
                       " tokens is longer than network.max_positions = " + std::to_string(table_.size(0)));
    return table_.narrow(0, 0, count);
  }

 private:
  torch::Tensor table_;
};
TORCH_MODULE(Positions);

class Tqn final : public rle::QNetwork {
 public:
  static rle::Keys keys() {
    rle::Keys keys{
        rle::Key("encoder_layers", std::int64_t{2}, "transformer encoder layers (0: decoder-only, over the tokens)")
            .min(0),
        rle::Key("decoder_layers", std::int64_t{2}, "transformer decoder layers (0: encoder-only)").min(0),
        rle::Key("heads", std::int64_t{0}, "attention heads; 0: d_model (the paper); must divide d_model").min(0),
        rle::Key("dim_feedforward", std::int64_t{256}, "width of each transformer layer's feed-forward block").min(1),
        rle::Key("dropout", 0.1, "dropout inside the transformer layers").min(0).max(1),
        rle::Key("hidden_sizes", rle::IntList{128, 256}, "widths of the ReLU head after the decoder").min(1),
        rle::Key("attend_over", std::string("batch"),
                 "what a sequence is: the minibatch's observations, one token each (the paper); each observation "
                 "alone (a per-sample network: the control for attention across samples); or one observation's "
                 "features, one token each (embedded to d_model; the head reads their mean)")
            .one_of({"batch", "sample", "features"}),
        rle::Key("d_model", std::int64_t{0},
                 "token width: 0 is the observation itself (the paper; with attend_over = \"features\" d_model "
                 "must be set), else a linear embedding of each token to this width")
            .min(0),
        rle::Key("positional_encoding", std::string("none"),
                 "added to the tokens by position in their sequence (the minibatch's rows, or the features): "
                 "none (the paper), sinusoidal or learned")
            .one_of({"none", "sinusoidal", "learned"}),
        rle::Key("max_positions", std::int64_t{256}, "the longest sequence positional encodings cover").min(1),
        rle::Key("norm_first", false, "pre-norm layers, x + block(norm(x)), instead of post-norm (the paper)"),
        rle::Key("share_layers", false,
                 "the encoder's layers are one layer applied encoder_layers times, and so are the decoder's (as the "
                 "paper's text says; its code does not)"),
        rle::Key("fused", true,
                 "attention, each dropout + residual + layer norm, and the feed-forward blocks as hand-written "
                 "kernels with their backward passes rather than LibTorch's ops: the same function, equal up to "
                 "float rounding, faster; every combination of the other keys (false: the op-by-op reference)"),
    };
    for (auto& key : rle::inference::HeadOptions::keys()) keys.push_back(key);
    return keys;
  }

  Tqn(const rle::ConfigView& config, const rle::NetworkContext& context) : options_(options(config, context)) {
    if (options_.embedding)
      embedding_ = register_module(
          "embedding", torch::nn::Linear(options_.attend_over == AttendOver::features ? 1 : context.observation_size,
                                         options_.d_model));
    if (options_.positions != "none")
      positions_ =
          register_module("positional", Positions(options_.positions, options_.max_positions, options_.d_model));
    encoder_ = register_module("encoder", Stack(options_, false, options_.encoder_layers));
    decoder_ = register_module("decoder", Stack(options_, true, options_.decoder_layers));
    head_.emplace(*this, options_.d_model, context.n_actions,
                  rle::inference::HeadOptions::from(config, "hidden_sizes"));
  }

  // Acting: forward() on one observation in double: a sequence of one token (over the batch or per
  // sample alike), where every attention has a single key, or of its features. In training mode it
  // draws forward()'s dropout masks (fused or not: both draw one seed per mask, in the same order,
  // below p = 1, where the op-by-op form draws none).
  bool act(std::span<const float> observation, std::span<float> q_values) override {
    if (is_training() && options_.dropout >= 1) return false;
    // The sequence: the observation as one token (over the batch or per sample alike), or its
    // features as tokens, embedded and positioned as tokens() does.
    const bool features = options_.attend_over == AttendOver::features;
    Tokens x = features ? Tokens(observation.size()) : Tokens{{observation.begin(), observation.end()}};
    if (features)
      for (std::size_t t = 0; t < x.size(); ++t) x[t] = {observation[t]};
    if (embedding_) x = linear_tokens(embedding_->weight, embedding_->bias, x);
    if (positions_) {
      const float* position = positions_->first(static_cast<std::int64_t>(x.size())).data_ptr<float>();
      for (std::size_t t = 0; t < x.size(); ++t)
        for (std::size_t i = 0; i < x[t].size(); ++i) x[t][i] += position[t * x[t].size() + i];
    }
    const auto memory = encoder_->empty() ? x : encoder_->act(x, {});
    const auto y = decoder_->empty() ? memory : decoder_->act(x, memory);
    std::vector<double> row = y[0];  // the one token, or the mean of the features' tokens
    if (features) {
      for (std::size_t t = 1; t < y.size(); ++t)
        for (std::size_t i = 0; i < row.size(); ++i) row[i] += y[t][i];
      for (auto& v : row) v /= static_cast<double>(y.size());
    }
    head_->act(row, q_values);
    return true;
  }

  torch::Tensor forward(torch::Tensor x) override {
    const auto tokens = this->tokens(x);
    auto memory = encoder_->empty() ? tokens : encoder_->forward(tokens, {});
    const auto y = decoder_->empty() ? memory : decoder_->forward(tokens, memory);
    // One row per observation: [1, B, d] or [B, 1, d] as [B, d], or the mean of its features' tokens.
    const auto rows =
        options_.attend_over == AttendOver::features ? y.mean(1) : y.reshape({x.size(0), options_.d_model});
    return head_->forward(rows);
  }

  void resample_noise() override { head_->resample_noise(); }
  void clear_noise() override { head_->clear_noise(); }

 private:
  static Options options(const rle::ConfigView& config, const rle::NetworkContext& context) {
    const auto over = config.get_string("attend_over");
    const AttendOver attend_over = over == "batch"    ? AttendOver::batch
                                   : over == "sample" ? AttendOver::sample
                                                      : AttendOver::features;
    std::int64_t d_model = config.get_int("d_model");
    const bool embedding = d_model > 0;
    if (attend_over == AttendOver::features && !embedding)
      throw rle::ConfigError(
          "network.d_model",
          "network.d_model must be set (> 0) with network.attend_over = \"features\": each feature is "
          "a token embedded to d_model");
    if (!embedding) d_model = context.observation_size;
    const std::int64_t heads = config.get_int("heads") == 0 ? d_model : config.get_int("heads");
    if (d_model % heads != 0)
      throw rle::ConfigError("network.heads", "network.heads = " + std::to_string(heads) + " must divide d_model " +
                                                  std::to_string(d_model) +
                                                  (embedding ? "" : " (the observation size)"));
    if (config.get_int("encoder_layers") + config.get_int("decoder_layers") == 0)
      throw rle::ConfigError("network.encoder_layers",
                             "network.encoder_layers and network.decoder_layers are both 0: the TQN needs a layer");
    return {.d_model = d_model,
            .heads = heads,
            .feedforward = config.get_int("dim_feedforward"),
            .encoder_layers = config.get_int("encoder_layers"),
            .decoder_layers = config.get_int("decoder_layers"),
            .max_positions = config.get_int("max_positions"),
            .dropout = config.get_double("dropout"),
            .attend_over = attend_over,
            .positions = config.get_string("positional_encoding"),
            .embedding = embedding,
            .norm_first = config.get_bool("norm_first"),
            .share_layers = config.get_bool("share_layers"),
            .fused = config.get_bool("fused")};
  }

  // The observations [B, obs] as sequences [N, S, d_model]: [1, B, d] (the minibatch), [B, 1, d]
  // (each alone) or [B, obs, d] (the features).
  torch::Tensor tokens(const torch::Tensor& x) const {
    torch::Tensor t;
    switch (options_.attend_over) {
      case AttendOver::batch: t = x.unsqueeze(0); break;
      case AttendOver::sample: t = x.unsqueeze(1); break;
      case AttendOver::features: t = x.unsqueeze(2); break;
    }
    if (embedding_) t = affine(t, embedding_->weight, embedding_->bias);
    if (positions_) t = t + positions_->first(t.size(1));
    return t;
  }

  Options options_;
  torch::nn::Linear embedding_{nullptr};
  Positions positions_{nullptr};
  Stack encoder_{nullptr}, decoder_{nullptr};
  std::optional<rle::inference::QHead> head_;  // built after the stacks, as its parameters follow theirs
};

}  // namespace

RLE_PLUGIN("tqn", "1.14.0",
           rle::network<Tqn>("tqn", "1.14.0",
                             "the paper's Transformer Q-Network: encoder-decoder over the minibatch, then a ReLU head"))
