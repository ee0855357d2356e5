// The network plugins' variants, the tqn plugin's design switches (attend_over, d_model,
// positional_encoding, norm_first, encoder-only and decoder-only stacks, share_layers) and the Q
// heads' dueling streams and noisy layers, against PyTorch 1.13 models with the same parameter
// names (tests/unit/reference/make_network_variants.py), and their properties.
#include "../support/torch_doctest.hpp"

#include <nlohmann/json.hpp>

#include "../support/networks.hpp"
#include "../support/plugins.hpp"
#include "../support/temp_dir.hpp"
#include "io/json.hpp"
#include "train/evaluate.hpp"
#include "train/model_io.hpp"

using namespace rle;
using engine::Json;
using test::make_network;
using test::matrix;

namespace {

const Json& variants() {
  static const Json doc = [] {
    const std::string path = std::string(RLE_TEST_UNIT_REFERENCE_DIR) + "/network_variants.json";
    return engine::parse_json(test::read_file(path), path);
  }();
  return doc;
}

// The plugin's keys of a reference case: its switches and the reference's small widths.
std::map<std::string, Value> keys_of(const Json& case_) {
  std::map<std::string, Value> keys;
  for (const auto& [key, value] : variants().at("widths").at(case_.at("plugin").get<std::string>()).items()) {
    if (value.is_array()) {
      IntList widths;
      for (const auto& w : value) widths.push_back(static_cast<std::int64_t>(w.get<double>()));
      keys[key] = widths;
    } else {
      keys[key] = static_cast<std::int64_t>(value.get<double>());
    }
  }
  for (const auto& [key, value] : case_.at("keys").items()) {
    if (value.is_string()) keys[key] = value.get<std::string>();
    else if (value.is_boolean()) keys[key] = value.get<bool>();
    else keys[key] = static_cast<std::int64_t>(value.get<double>());
  }
  return keys;
}

double max_difference(const torch::Tensor& a, const torch::Tensor& b) { return (a - b).abs().max().item<double>(); }

}  // namespace

TEST_CASE("every network variant reproduces its PyTorch model: parameter count and forward pass in eval mode") {
  for (const auto& [name, case_] : variants().at("cases").items()) {
    CAPTURE(name);
    auto net = make_network(case_.at("plugin").get<std::string>(), keys_of(case_));
    CHECK(engine::parameter_count(*net) == static_cast<std::int64_t>(case_.at("n_parameters").get<double>()));
    engine::load_state_dict(*net, case_.at("state_dict"), name);
    net->eval();
    torch::NoGradGuard no_grad;
    for (const std::string batch : {"16", "1"}) {
      CAPTURE(batch);
      const auto out = net->forward(matrix(case_.at("input_batch" + batch)));
      const auto expected = matrix(case_.at("output_batch" + batch));
      REQUIRE(out.sizes() == expected.sizes());
      const double error = max_difference(out, expected);
      MESSAGE(name << ", batch " << batch << ": max |C++ - PyTorch| = " << error);
      CHECK(error <= 1e-5);
    }
  }
}

TEST_CASE("every network variant's acting fast path agrees with forward(), in eval and train mode") {
  for (const auto& [name, case_] : variants().at("cases").items()) {
    CAPTURE(name);
    auto keys = keys_of(case_);
    auto net = make_network(case_.at("plugin").get<std::string>(), keys);
    engine::load_state_dict(*net, case_.at("state_dict"), name);
    const auto row = matrix(case_.at("input_batch1"));
    torch::NoGradGuard no_grad;
    for (const bool training : {false, true}) {
      CAPTURE(training);
      net->train(training);
      torch::manual_seed(5);
      const auto slow = net->forward(row).contiguous();
      const auto next_slow = torch::randint(1 << 30, {1}).item<std::int64_t>();
      std::vector<float> fast(3);
      torch::manual_seed(5);
      REQUIRE(net->act({row.data_ptr<float>(), 6}, fast));                    // features too: a sequence of obs tokens
      CHECK(torch::randint(1 << 30, {1}).item<std::int64_t>() == next_slow);  // the same masks drawn
      const float* s = slow.data_ptr<float>();
      for (std::size_t a = 0; a < 3; ++a) CHECK(std::abs(fast[a] - s[a]) <= 1e-6 * std::max(1.0f, std::abs(s[a])));
    }
  }
}

TEST_CASE("attend_over sample and features are batch-independent: a row's Q is a function of that row") {
  for (const std::map<std::string, Value>& keys :
       {std::map<std::string, Value>{{"attend_over", std::string("sample")}},
        std::map<std::string, Value>{{"attend_over", std::string("features")}, {"d_model", std::int64_t{8}}},
        std::map<std::string, Value>{{"attend_over", std::string("features")},
                                     {"d_model", std::int64_t{8}},
                                     {"positional_encoding", std::string("learned")},
                                     {"norm_first", true}}}) {
    torch::manual_seed(0);
    auto net = make_network("tqn", keys);
    net->eval();
    torch::NoGradGuard no_grad;
    const auto batch = torch::randn({16, 6});
    auto changed = batch.clone();
    changed[5] += 1.0;
    const auto full = net->forward(batch), other = net->forward(changed);
    CHECK(torch::equal(full[0], other[0]));  // row 0 does not see row 5
    CHECK_FALSE(torch::equal(full[5], other[5]));
    // nor, beyond rounding (one row multiplies by matrix-vector products), the batch's size
    CHECK(max_difference(net->forward(batch.slice(0, 0, 1))[0], full[0]) <= 1e-6);
  }
  // The paper's attention over the minibatch couples them (tests/unit/test_networks.cpp), and so
  // does a positional encoding of the minibatch's rows.
}

TEST_CASE("the design switches' bad combinations are one-line config errors naming the key") {
  CHECK_THROWS_WITH(make_network("tqn", {{"attend_over", std::string("features")}}),
                    doctest::Contains("network.d_model must be set (> 0) with network.attend_over = \"features\""));
  CHECK_THROWS_WITH(make_network("tqn", {{"encoder_layers", std::int64_t{0}}, {"decoder_layers", std::int64_t{0}}}),
                    doctest::Contains("network.encoder_layers and network.decoder_layers are both 0"));
  CHECK_THROWS_WITH(make_network("tqn", {{"d_model", std::int64_t{10}}, {"heads", std::int64_t{4}}}),
                    "network.heads = 4 must divide d_model 10");
  CHECK_THROWS_WITH(make_network("tqn", {{"attend_over", std::string("rows")}}),
                    doctest::Contains("network.attend_over"));
  auto learned =
      make_network("tqn", {{"positional_encoding", std::string("learned")}, {"max_positions", std::int64_t{8}}});
  CHECK_THROWS_WITH(learned->forward(torch::randn({9, 6})), doctest::Contains("longer than network.max_positions = 8"));
}

TEST_CASE("dueling heads: the mean over actions of Q is the value stream, Q = V + A - mean(A)") {
  for (const std::string plugin : {"mlp", "tqn"}) {
    CAPTURE(plugin);
    torch::manual_seed(2);
    auto net = make_network(plugin, {{"dueling", true}, {"hidden_sizes", IntList{32}}});
    net->eval();
    torch::NoGradGuard no_grad;
    auto params = net->named_parameters();
    CHECK(params["value.weight"].sizes() == std::vector<std::int64_t>{1, 32});
    CHECK(params["advantage.weight"].sizes() == std::vector<std::int64_t>{3, 32});
    CHECK_FALSE(params.contains("fc2.weight"));
    if (plugin != "mlp") continue;  // the MLP's trunk is fc1 alone: recompute V from it
    const auto x = torch::randn({20, 6});
    const auto h = torch::relu(torch::addmm(params["fc1.bias"], x, params["fc1.weight"].t()));
    const auto value = torch::addmm(params["value.bias"], h, params["value.weight"].t()).squeeze(1);
    CHECK(max_difference(net->forward(x).mean(1), value) <= 1e-6);
  }
}

TEST_CASE(
    "noisy layers: factorised noise of mean 0 and variance 2 / pi, drawn only when asked, dropped by clear_noise") {
  torch::manual_seed(3);
  auto net = make_network("mlp", {{"noisy", true}});
  auto buffers = net->named_buffers();
  const auto& epsilon = buffers["fc2.weight_epsilon"];             // [256, 256]
  CHECK(torch::count_nonzero(epsilon).item<std::int64_t>() == 0);  // no noise before the first draw
  torch::NoGradGuard no_grad;
  const auto x = torch::randn({16, 6});
  const auto mean_only = net->forward(x);
  net->resample_noise();
  // f(e) = sign(e) sqrt(|e|), e ~ N(0, 1): mean 0, E f(e)^2 = E|e| = sqrt(2 / pi); the product of
  // two independent ones has variance 2 / pi.
  CHECK(std::abs(epsilon.mean().item<double>()) < 0.02);
  CHECK(epsilon.var().item<double>() == doctest::Approx(2 / M_PI).epsilon(0.03));
  const auto noisy = net->forward(x);
  CHECK_FALSE(torch::equal(noisy, mean_only));
  CHECK(torch::equal(net->forward(x), noisy));  // the same noise until the next draw
  net->train(), net->eval();
  CHECK(torch::equal(net->forward(x), noisy));  // train() and eval() leave it alone
  // Drawn from LibTorch's generator: the same seed, the same noise.
  const auto first = epsilon.clone();
  torch::manual_seed(8);
  net->resample_noise();
  const auto a = epsilon.clone();
  torch::manual_seed(8);
  net->resample_noise();
  CHECK(torch::equal(epsilon, a));
  CHECK_FALSE(torch::equal(epsilon, first));
  net->clear_noise();
  CHECK(torch::equal(net->forward(x), mean_only));
  // The plain networks draw nothing.
  auto plain = make_network("mlp");
  torch::manual_seed(9);
  plain->resample_noise();
  const auto after = torch::randint(1 << 30, {1}).item<std::int64_t>();
  torch::manual_seed(9);
  CHECK(torch::randint(1 << 30, {1}).item<std::int64_t>() == after);
}

TEST_CASE("greedy evaluation plays a noisy network with its mean weights") {
  torch::manual_seed(4);
  auto net = make_network("mlp", {{"noisy", true}});
  net->resample_noise();
  auto env = test::make_env("acrobot");
  const auto noisy_free = [&] {
    for (const auto& item : net->named_buffers())
      if (item.key().find("epsilon") != std::string::npos &&
          torch::count_nonzero(item.value()).item<std::int64_t>() != 0)
        return false;
    return true;
  };
  CHECK_FALSE(noisy_free());
  const auto first =
      engine::evaluate_greedy(*net, *env, {"acrobot", "mlp"}, {.episodes = 1, .seed = 7, .max_episode_steps = 30});
  CHECK(noisy_free());
  net->resample_noise();  // new noise: the evaluation drops it again and plays the same episode
  const auto again =
      engine::evaluate_greedy(*net, *env, {"acrobot", "mlp"}, {.episodes = 1, .seed = 7, .max_episode_steps = 30});
  CHECK(noisy_free());
  CHECK(again[0].max_q == first[0].max_q);
}
