// The Q-value head of a network: ReLU layers, then one output per action or (dueling, Wang et al.
// 2016) a value and an advantage stream, Q = V + A - mean_a A; with noisy layers (factorised
// Gaussian, Fortunato et al. 2018) in place of linear ones if asked. Its layers are registered in
// the owning network with PyTorch's names (fc1 .. fcN, then fc{N+1}, or value and advantage), and
// it runs on rle/kernels/inference.hpp's ReLU stack, forward() and the acting fast path alike.
#pragma once

#include <torch/nn/module.h>
#include <torch/nn/modules/linear.h>

#include <cmath>
#include <span>
#include <string>
#include <vector>

#include "rle/config.hpp"
#include "rle/kernels/inference.hpp"

namespace rle::inference {

// A factorised Gaussian noisy linear layer: W = weight_mu + weight_sigma (f(e_out) f(e_in)^T) and
// b = bias_mu + bias_sigma f(e_out), f(x) = sign(x) sqrt(|x|), e ~ N(0, 1) drawn from LibTorch's
// generator by resample() (so runs are reproducible and resume exactly) and kept, as the buffers
// weight_epsilon and bias_epsilon, until the next; clear() sets them to 0 (the mean weights).
// weight_mu, bias_mu ~ U(-1 / sqrt(in), 1 / sqrt(in)) and the sigmas sigma0 / sqrt(in), as the paper.
// Unlike many PyTorch versions the noise does not follow train()/eval() (that is dropout's): the
// network's owner says when to draw it (QNetwork::resample_noise, clear_noise).
class NoisyLinearImpl : public torch::nn::Module {
 public:
  NoisyLinearImpl(std::int64_t in, std::int64_t out, double sigma0) {
    const double bound = 1.0 / std::sqrt(static_cast<double>(in)), sigma = sigma0 / std::sqrt(static_cast<double>(in));
    weight_mu = register_parameter("weight_mu", torch::empty({out, in}).uniform_(-bound, bound));
    weight_sigma = register_parameter("weight_sigma", torch::full({out, in}, sigma));
    bias_mu = register_parameter("bias_mu", torch::empty({out}).uniform_(-bound, bound));
    bias_sigma = register_parameter("bias_sigma", torch::full({out}, sigma));
    weight_epsilon = register_buffer("weight_epsilon", torch::zeros({out, in}));
    bias_epsilon = register_buffer("bias_epsilon", torch::zeros({out}));
  }

  void resample() {
    torch::NoGradGuard no_grad;
    auto f = [](const torch::Tensor& e) { return e.sign() * e.abs().sqrt(); };
    const auto e_in = f(torch::randn({weight_mu.size(1)})), e_out = f(torch::randn({weight_mu.size(0)}));
    weight_epsilon.copy_(torch::outer(e_out, e_in));
    bias_epsilon.copy_(e_out);
  }
  void clear() {
    torch::NoGradGuard no_grad;
    weight_epsilon.zero_(), bias_epsilon.zero_();
  }
  torch::Tensor weight() const { return weight_mu + weight_sigma * weight_epsilon; }
  torch::Tensor bias() const { return bias_mu + bias_sigma * bias_epsilon; }

  torch::Tensor weight_mu, weight_sigma, bias_mu, bias_sigma, weight_epsilon, bias_epsilon;
};
TORCH_MODULE(NoisyLinear);

struct HeadOptions {
  IntList hidden;
  bool dueling = false, noisy = false;
  double sigma0 = 0.5;

  // The keys that choose them (besides the hidden widths, which each network names).
  static Keys keys() {
    return {Key("dueling", false, "a value and an advantage stream after the hidden layers: Q = V + A - mean(A)"),
            Key("noisy", false, "factorised Gaussian noisy linear layers (noisy nets): explore with greedy actions"),
            Key("sigma0", 0.5, "noisy layers' initial noise scale, sigma = sigma0 / sqrt(inputs)").greater_than(0)};
  }
  static HeadOptions from(const ConfigView& config, const std::string& hidden_key) {
    return {config.get_ints(hidden_key), config.get_bool("dueling"), config.get_bool("noisy"),
            config.get_double("sigma0")};
  }
};

class QHead {
 public:
  QHead(torch::nn::Module& owner, std::int64_t in, std::int64_t n_actions, const HeadOptions& o) : dueling_(o.dueling) {
    auto add = [&](const std::string& name, std::int64_t from, std::int64_t to) {
      if (o.noisy) noisy_.push_back(owner.register_module(name, NoisyLinear(from, to, o.sigma0)));
      else linear_.push_back(owner.register_module(name, torch::nn::Linear(from, to)));
    };
    for (const std::int64_t width : o.hidden) add("fc" + std::to_string(layers() + 1), in, width), in = width;
    hidden_ = layers();
    if (dueling_) add("value", in, 1), add("advantage", in, n_actions);
    else add("fc" + std::to_string(layers() + 1), in, n_actions);
  }

  // [B, in] -> [B, n_actions].
  torch::Tensor forward(const torch::Tensor& x) const {
    const auto params = parameters();
    if (!dueling_) return relu_stack(params, x);
    const std::size_t trunk = 2 * hidden_;
    const auto h = hidden_ == 0 ? x : torch::relu(relu_stack({params.begin(), params.begin() + trunk}, x));
    const auto value = relu_stack({params[trunk], params[trunk + 1]}, h);
    const auto advantage = relu_stack({params[trunk + 2], params[trunk + 3]}, h);
    return value + advantage - advantage.mean(1, true);
  }

  // The same on one row in double, into q (the fast path).
  void act(std::vector<double> x, std::span<float> q) const {
    torch::NoGradGuard no_grad;
    const auto params = parameters();
    if (!dueling_) return relu_stack(params, std::move(x), q);
    std::vector<double> y;
    for (std::size_t i = 0; i < hidden_; ++i) {
      linear(params[2 * i], params[2 * i + 1], x, y);
      relu(y);
      std::swap(x, y);
    }
    std::vector<double> value, advantage;
    linear(params[2 * hidden_], params[2 * hidden_ + 1], x, value);
    linear(params[2 * hidden_ + 2], params[2 * hidden_ + 3], x, advantage);
    double mean = 0;
    for (double a : advantage) mean += a;
    mean /= static_cast<double>(advantage.size());
    for (std::size_t a = 0; a < advantage.size(); ++a) q[a] = static_cast<float>(value[0] + advantage[a] - mean);
  }

  void resample_noise() {
    for (auto& layer : noisy_) layer->resample();
  }
  void clear_noise() {
    for (auto& layer : noisy_) layer->clear();
  }

 private:
  std::size_t layers() const { return linear_.size() + noisy_.size(); }
  // Each layer's weight and bias, in order (a noisy layer's with its current noise).
  std::vector<torch::Tensor> parameters() const {
    std::vector<torch::Tensor> params;
    for (const auto& l : linear_) params.insert(params.end(), {l->weight, l->bias});
    for (const auto& l : noisy_) params.insert(params.end(), {l->weight(), l->bias()});
    return params;
  }

  bool dueling_;
  std::size_t hidden_ = 0;
  std::vector<torch::nn::Linear> linear_;
  std::vector<NoisyLinear> noisy_;
};

}  // namespace rle::inference
