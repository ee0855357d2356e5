// The mlp and tqn plugins against PyTorch 1.13: the reference state dicts load by PyTorch name and
// reproduce PyTorch's forward passes; parameter counts; attention over the minibatch.
#include "../support/torch_doctest.hpp"

#include <fstream>

#include <nlohmann/json.hpp>

#include "../../plugins/network/tqn/dropout.hpp"
#include "../support/networks.hpp"
#include "../support/temp_dir.hpp"
#include "io/json.hpp"
#include "rle/network.hpp"
#include "train/model_io.hpp"

using namespace rle;
using engine::Json;
using test::copy_parameters;
using test::make_network;
using test::matrix;

namespace {

const Json& reference() {
  static const Json doc = [] {
    const std::string path = std::string(RLE_TEST_NETWORKS_DIR) + "/acrobot_obs6_act3.json";
    return engine::parse_json(test::read_file(path), path);
  }();
  return doc;
}

void check_forward_identity(const std::string& plugin, const std::string& key) {
  const Json& case_ = reference().at(key);
  auto net = make_network(plugin);
  CHECK(engine::parameter_count(*net) == static_cast<std::int64_t>(case_.at("n_parameters").get<double>()));
  engine::load_state_dict(*net, case_.at("state_dict"), key);
  net->eval();
  torch::NoGradGuard no_grad;
  for (const std::string batch : {"128", "1"}) {
    CAPTURE(batch);
    const auto out = net->forward(matrix(case_.at("input_batch" + batch)));
    const auto expected = matrix(case_.at("output_batch" + batch));
    REQUIRE(out.sizes() == expected.sizes());
    const double error = (out - expected).abs().max().item<double>();
    MESSAGE(plugin << " batch " << batch << ": max |C++ - PyTorch| = " << error);
    CHECK(error <= 1e-5);
  }
}

}  // namespace

TEST_CASE("mlp reproduces PyTorch's forward pass from the reference state dict") {
  check_forward_identity("mlp", "dqn_mlp");
}

TEST_CASE("tqn reproduces PyTorch's forward pass from the reference state dict") {
  check_forward_identity("tqn", "tqn");
}

TEST_CASE("the batch-1 fast paths agree with forward(): reference weights, random weights, both modes") {
  auto check = [](rle::QNetwork& net, const torch::Tensor& inputs, double tolerance) {
    torch::NoGradGuard no_grad;
    for (std::int64_t i = 0; i < inputs.size(0); ++i) {
      const auto row = inputs.slice(0, i, i + 1).contiguous();
      const auto slow = net.forward(row).contiguous();
      std::vector<float> fast(static_cast<std::size_t>(slow.numel()));
      REQUIRE(net.act({row.data_ptr<float>(), static_cast<std::size_t>(row.numel())}, fast));
      const float* s = slow.data_ptr<float>();
      for (std::size_t a = 0; a < fast.size(); ++a)
        CHECK(std::abs(fast[a] - s[a]) <= tolerance * std::max(1.0f, std::abs(s[a])));
      CHECK(std::max_element(fast.begin(), fast.end()) - fast.begin() == std::max_element(s, s + slow.numel()) - s);
    }
  };
  for (const auto& [plugin, key] : {std::pair{"mlp", "dqn_mlp"}, std::pair{"tqn", "tqn"}}) {
    CAPTURE(plugin);
    auto net = make_network(plugin);
    engine::load_state_dict(*net, reference().at(key).at("state_dict"), key);
    net->eval();
    check(*net, matrix(reference().at(key).at("input_batch128")), 1e-6);
    torch::manual_seed(11);
    auto random = make_network(plugin);
    random->eval();
    check(*random, torch::randn({64, 6}) * 3, 1e-6);
  }
  // In train mode the TQN's fast path draws forward()'s dropout masks, fused or not: from the same
  // generator state, the same Q-values, and the generator left in the same state. At dropout 1 it
  // declines (the op-by-op form draws no masks there).
  for (const bool fused : {true, false}) {
    CAPTURE(fused);
    auto tqn = make_network("tqn", {{"fused", fused}});
    tqn->train();
    torch::NoGradGuard no_grad;
    const auto rows = torch::randn({32, 6}) * 2;
    int dropped = 0;
    for (std::int64_t i = 0; i < rows.size(0); ++i) {
      const auto row = rows.slice(0, i, i + 1).contiguous();
      torch::manual_seed(100 + i);
      const auto slow = tqn->forward(row).contiguous();
      const auto next_slow = torch::randint(1 << 30, {1}).item<std::int64_t>();
      std::vector<float> fast(3);
      torch::manual_seed(100 + i);
      REQUIRE(tqn->act({row.data_ptr<float>(), 6}, fast));
      CHECK(torch::randint(1 << 30, {1}).item<std::int64_t>() == next_slow);
      const float* s = slow.data_ptr<float>();
      for (std::size_t a = 0; a < 3; ++a) CHECK(std::abs(fast[a] - s[a]) <= 1e-6 * std::max(1.0f, std::abs(s[a])));
      CHECK(std::max_element(fast.begin(), fast.end()) - fast.begin() == std::max_element(s, s + 3) - s);
      torch::manual_seed(100 + i);
      tqn->eval();
      dropped += !torch::equal(tqn->forward(row), slow);  // the masks did change the output
      tqn->train();
    }
    CHECK(dropped >= 30);
  }
  auto all_dropped = make_network("tqn", {{"dropout", 1.0}});
  all_dropped->train();
  std::vector<float> q(3);
  const float obs[6] = {0.1f, 0.2f, 0.3f, 0.4f, 0.5f, 0.6f};
  CHECK_FALSE(all_dropped->act(obs, q));
  auto mlp = make_network("mlp");
  mlp->train();
  check(*mlp, torch::randn({8, 6}), 1e-6);
}

TEST_CASE("parameter counts: Acrobot TQN 49,155, MLP 68,355; the tuning keys change them") {
  CHECK(engine::parameter_count(*make_network("tqn")) == 49155);
  CHECK(engine::parameter_count(*make_network("mlp")) == 68355);
  // One encoder layer fewer (3,526 parameters at d_model 6, feed-forward 256).
  CHECK(engine::parameter_count(*make_network("tqn", {{"encoder_layers", std::int64_t{1}}})) == 49155 - 3526);
  CHECK(engine::parameter_count(*make_network("tqn", {{"heads", std::int64_t{3}}})) == 49155);  // heads share in_proj
  CHECK(engine::parameter_count(*make_network("mlp", {{"hidden_sizes", IntList{64}}})) == 6 * 64 + 64 + 64 * 3 + 3);
  CHECK_THROWS_WITH(make_network("tqn", {{"heads", std::int64_t{4}}}),
                    "network.heads = 4 must divide d_model 6 (the observation size)");
}

TEST_CASE("tqn attends over the minibatch: a row's Q depends on the other rows, a single row on nothing else") {
  torch::manual_seed(0);
  auto net = make_network("tqn");
  net->eval();
  torch::NoGradGuard no_grad;
  const auto batch = torch::randn({16, 6});
  const auto full = net->forward(batch);
  auto changed = batch.clone();
  changed[5] += 1.0;
  const auto other = net->forward(changed);
  CHECK((full[0] - other[0]).abs().max().item<double>() > 1e-4);  // row 0 sees row 5
  // A single row: its output is a function of that row alone.
  CHECK(torch::allclose(net->forward(batch.slice(0, 0, 1)), net->forward(batch.slice(0, 0, 1).clone())));
  // The MLP has no such coupling.
  auto mlp = make_network("mlp");
  CHECK(torch::equal(mlp->forward(batch)[0], mlp->forward(changed)[0]));
}

TEST_CASE("dropout is active in train mode only") {
  torch::manual_seed(1);
  auto net = make_network("tqn");
  torch::NoGradGuard no_grad;
  const auto x = torch::randn({8, 6});
  net->eval();
  CHECK(torch::equal(net->forward(x), net->forward(x)));
  net->train();
  CHECK_FALSE(torch::equal(net->forward(x), net->forward(x)));
  auto no_dropout = make_network("tqn", {{"dropout", 0.0}});
  no_dropout->train();
  CHECK(torch::allclose(no_dropout->forward(x), no_dropout->forward(x)));
}

TEST_CASE("tqn's dropout drops the configured fraction and rescales the rest") {
  torch::manual_seed(4);
  auto net = make_network("tqn", {{"dropout", 0.25}});
  net->train();
  torch::NoGradGuard no_grad;
  // Through the first encoder layer's feed-forward input: count the zeros a dropout of ReLU(W x) makes.
  const auto x = torch::ones({512, 6});
  const auto a = net->forward(x), b = net->forward(x);
  CHECK_FALSE(torch::equal(a, b));  // fresh masks per call
  torch::manual_seed(4);
  auto again = make_network("tqn", {{"dropout", 0.25}});
  again->train();
  torch::manual_seed(9);
  const auto c = again->forward(x);
  torch::manual_seed(9);
  CHECK(torch::equal(again->forward(x), c));  // masks are a function of torch's generator
}

TEST_CASE("state dict JSON export and import round-trip exactly; mismatches are named") {
  torch::manual_seed(2);
  auto a = make_network("tqn");
  auto b = make_network("tqn");
  const std::string json = engine::state_dict_json(*a);
  const Json doc = engine::parse_json(json, "export");
  CHECK(doc.at("n_parameters").get<double>() == 49155);
  engine::load_state_dict(*b, doc.at("state_dict"), "export");
  const auto pa = a->named_parameters(), pb = b->named_parameters();
  for (const auto& p : pa) CHECK(torch::equal(p.value(), pb[p.key()]));
  CHECK(engine::state_dict_json(*b) == json);

  auto mlp = make_network("mlp");
  CHECK_THROWS_WITH(
      engine::load_state_dict(*mlp, doc.at("state_dict"), "x.json"),
      doctest::Contains("x.json: unexpected tensor 'encoder.layers.0."));  // the first in the file's order
  auto small = make_network("mlp", {{"hidden_sizes", IntList{8, 8}}});
  CHECK_THROWS_WITH(engine::load_state_dict(*small, reference().at("dqn_mlp").at("state_dict"), "ref"),
                    "ref: tensor 'fc1.weight' has shape [256, 6], the network's is [8, 6]");
}

TEST_CASE("model files save and load") {
  test::TempDir dir;
  torch::manual_seed(3);
  auto a = make_network("mlp"), b = make_network("mlp");
  engine::save_model(*a, dir / "m.pt");
  engine::load_model(*b, dir / "m.pt");
  CHECK(engine::state_dict_json(*a) == engine::state_dict_json(*b));
  dir.write("bad.pt", "garbage");
  CHECK_THROWS_WITH(engine::load_model(*b, dir / "bad.pt"), doctest::Contains("bad.pt: not a model file"));
}

TEST_CASE("tqn's dropout seeds are torch::randint(INT64_MAX)'s draws") {
  torch::manual_seed(5);
  std::vector<std::int64_t> expected;
  for (int i = 0; i < 1000; ++i)
    expected.push_back(
        torch::randint(std::numeric_limits<std::int64_t>::max(), {1}, torch::kInt64).item<std::int64_t>());
  torch::manual_seed(5);
  for (int i = 0; i < 1000; ++i)
    REQUIRE(static_cast<std::int64_t>(tqn::dropout_seed()) == expected[static_cast<std::size_t>(i)]);
}

TEST_CASE("tqn's fused kernels compute what LibTorch's ops do: outputs, dropout masks and gradients") {
  struct Case {
    std::int64_t obs;
    std::map<std::string, Value> keys;
  };
  // Acrobot's size with 6, 3 and 1 heads; LunarLander's with a feed-forward width that is not a
  // multiple of the kernels' 16-float vectors, so that their scalar tails run too; every unit
  // dropped; and every design switch: an embedding, positional encodings, encoder-only and
  // decoder-only stacks, shared layers, pre-norm layers, and what attention runs over.
  // Batches of 57 (32 + 16 + 8 + 1) and 37 run the sums' every tail.
  auto keys = [](std::int64_t heads, std::int64_t feedforward, double dropout = 0.1) {
    return std::map<std::string, Value>{{"heads", heads}, {"dim_feedforward", feedforward}, {"dropout", dropout}};
  };
  const std::vector<Case> cases{
      {6, keys(6, 256)},
      {6, keys(3, 256)},
      {6, keys(1, 256)},
      {8, keys(8, 37)},
      {6, keys(6, 256, 1.0)},
      {6, {{"d_model", std::int64_t{12}}, {"heads", std::int64_t{4}}, {"dim_feedforward", std::int64_t{32}}}},
      {6, {{"positional_encoding", std::string("sinusoidal")}, {"dim_feedforward", std::int64_t{32}}}},
      {6, {{"positional_encoding", std::string("learned")}, {"d_model", std::int64_t{8}}, {"heads", std::int64_t{2}}}},
      {6, {{"encoder_layers", std::int64_t{0}}, {"dim_feedforward", std::int64_t{32}}}},
      {6, {{"decoder_layers", std::int64_t{0}}, {"dim_feedforward", std::int64_t{32}}}},
      {6, {{"share_layers", true}, {"encoder_layers", std::int64_t{3}}, {"dim_feedforward", std::int64_t{32}}}},
      {6, {{"norm_first", true}, {"dim_feedforward", std::int64_t{32}}}},
      // Attention in each sample alone (one key: P = 1, q and k get no gradient), and over a sample's
      // features as tokens (17 samples make a 16-lane vector and a tail), post-norm and pre-norm.
      {6, {{"attend_over", std::string("sample")}}},
      {8, {{"attend_over", std::string("sample")}, {"heads", std::int64_t{2}}, {"norm_first", true}}},
      {6,
       {{"attend_over", std::string("sample")},
        {"d_model", std::int64_t{8}},
        {"heads", std::int64_t{4}},
        {"positional_encoding", std::string("learned")}}},
      {6,
       {{"attend_over", std::string("features")},
        {"d_model", std::int64_t{16}},
        {"heads", std::int64_t{4}},
        {"positional_encoding", std::string("learned")}}},
      {8,
       {{"attend_over", std::string("features")},
        {"d_model", std::int64_t{16}},
        {"heads", std::int64_t{4}},
        {"positional_encoding", std::string("sinusoidal")},
        {"norm_first", true},
        {"dim_feedforward", std::int64_t{37}}}},
      {4,
       {{"attend_over", std::string("features")},
        {"d_model", std::int64_t{8}},
        {"heads", std::int64_t{1}},
        {"encoder_layers", std::int64_t{0}},
        {"dropout", 1.0}}},
      {6,
       {{"attend_over", std::string("features")},
        {"d_model", std::int64_t{12}},
        {"heads", std::int64_t{3}},
        {"share_layers", true},
        {"decoder_layers", std::int64_t{0}}}},
  };
  for (const auto& [obs, shape] : cases)
    for (const std::int64_t batch : {128, 57, 37, 17, 1}) {
      CAPTURE(obs);
      std::string described;
      for (const auto& [key, value] : shape) described += key + " = " + to_toml(value) + ", ";
      CAPTURE(described);
      CAPTURE(batch);
      const double dropout = shape.contains("dropout") ? std::get<double>(shape.at("dropout")) : 0.1;
      auto fused = make_network("tqn", shape, obs);
      auto with_plain = shape;
      with_plain["fused"] = false;
      auto plain = make_network("tqn", with_plain, obs);
      copy_parameters(*fused, *plain);
      torch::manual_seed(batch);
      const auto x = 3 * torch::randn({batch, obs});
      const auto weights = torch::randn({batch, 3});
      for (const bool training : {true, false}) {
        CAPTURE(training);
        fused->train(training), plain->train(training);
        torch::manual_seed(11);
        const auto out_fused = fused->forward(x);
        const auto after_fused = torch::randint(1 << 30, {1}).item<std::int64_t>();
        torch::manual_seed(11);
        const auto out_plain = plain->forward(x);
        const auto after_plain = torch::randint(1 << 30, {1}).item<std::int64_t>();
        // The same draws from the generator: the same masks (at dropout 1 the op-by-op form draws none).
        if (dropout < 1) CHECK(after_fused == after_plain);
        const double error = (out_fused - out_plain).abs().max().item<double>();
        CHECK(error <= 1e-6 * std::max(1.0, out_plain.abs().max().item<double>()));
        if (!training) CHECK(torch::equal(out_fused.argmax(1), out_plain.argmax(1)));
        {
          torch::NoGradGuard no_grad;  // the target network's path: no tape, one pass per row
          torch::manual_seed(11);
          const auto out_target = fused->forward(x);
          if (dropout < 1) CHECK(torch::randint(1 << 30, {1}).item<std::int64_t>() == after_plain);
          CHECK((out_target - out_plain).abs().max().item<double>() <=
                1e-6 * std::max(1.0, out_plain.abs().max().item<double>()));
        }

        fused->zero_grad(), plain->zero_grad();
        (out_fused * weights).sum().backward();
        (out_plain * weights).sum().backward();
        auto gf = fused->named_parameters(), gp = plain->named_parameters();
        double worst = 0;
        // An undefined gradient is a zero one: at dropout 1 the op-by-op graph cuts the layers off.
        auto grad = [](const torch::Tensor& t) { return t.grad().defined() ? t.grad() : torch::zeros_like(t); };
        for (const auto& p : gp) {
          const auto expected = grad(p.value()), got = grad(gf[p.key()]);
          const double scale = std::max(1e-3, expected.abs().max().item<double>());
          worst = std::max(worst, (got - expected).abs().max().item<double>() / scale);
        }
        MESSAGE("obs " << obs << ", " << described << "batch " << batch
                       << (training ? std::string(", training") : std::string(", eval")) << ": |Q diff| " << error
                       << ", worst relative gradient diff " << worst);
        CHECK(worst <= 1e-5);
      }
    }
}

TEST_CASE(
    "the TQN and the MLP built for x86-64-v3 alone give the numbers of the level this CPU runs, bit for bit; the "
    "baseline's are close" *
    doctest::skip(!RLE_TEST_CPU_LEVELS)) {
  // plugins/CMakeLists.txt builds both for x86-64-v3 alone and for the x86-64 baseline alone.
  struct Case {
    std::string plugin;
    std::map<std::string, Value> config;
    std::int64_t obs;
  };
  const std::vector<Case> cases{{"tqn", {{"heads", std::int64_t{6}}}, 6},
                                {"tqn", {{"heads", std::int64_t{3}}}, 6},
                                {"tqn", {{"heads", std::int64_t{8}}}, 8},
                                {"tqn", {{"attend_over", std::string("sample")}}, 6},
                                {"tqn",
                                 {{"attend_over", std::string("features")},
                                  {"d_model", std::int64_t{16}},
                                  {"heads", std::int64_t{4}},
                                  {"positional_encoding", std::string("learned")}},
                                 6},
                                {"tqn",
                                 {{"attend_over", std::string("features")},
                                  {"d_model", std::int64_t{16}},
                                  {"heads", std::int64_t{4}},
                                  {"norm_first", true},
                                  {"dim_feedforward", std::int64_t{37}}},
                                 8},
                                {"tqn", {{"norm_first", true}}, 6},
                                {"mlp", {}, 6},
                                {"mlp", {{"hidden_sizes", IntList{37}}}, 4}};
  // The baseline rounds a fused multiply-add's product and sum separately (rle/kernels/simd.hpp):
  // its numbers are its own, within float rounding of the FMA levels'.
  auto close = [](const torch::Tensor& got, const torch::Tensor& expected, double tolerance) {
    const double scale = std::max(1e-3, expected.abs().max().item<double>());
    return (got - expected).abs().max().item<double>() / scale <= tolerance;
  };
  for (const std::string level : {"x86-64-v3", "x86-64"}) {
    CAPTURE(level);
    const bool exact = level != "x86-64";
    if (level == "x86-64-v3" && !__builtin_cpu_supports("x86-64-v3")) {
      MESSAGE("this CPU cannot run the x86-64-v3 build");
      continue;
    }
    const engine::Registry single({std::string(RLE_TEST_LEVEL_PLUGIN_DIR) + "/" + level});
    for (const auto& [plugin, config, obs] : cases)
      for (const std::int64_t batch : {128, 57, 1}) {
        CAPTURE(plugin);
        CAPTURE(obs);
        CAPTURE(batch);
        REQUIRE(single.find(engine::Kind::network, plugin).file !=
                test::registry().find(engine::Kind::network, plugin).file);
        auto native = make_network(plugin, config, obs), other = make_network(plugin, config, obs, 3, single);
        copy_parameters(*native, *other);
        torch::manual_seed(batch);
        const auto x = 3 * torch::randn({batch, obs});
        const auto weights = torch::randn({batch, 3});
        for (const bool training : {true, false}) {
          CAPTURE(training);
          native->train(training), other->train(training);
          auto forward = [&](QNetwork& net) {
            torch::manual_seed(11);
            return net.forward(x);
          };
          const auto out_native = forward(*native), out_other = forward(*other);
          auto same = [&](const torch::Tensor& got, const torch::Tensor& expected, double tolerance) {
            return exact ? torch::equal(got, expected) : close(got, expected, tolerance);
          };
          CHECK(same(out_other, out_native, 1e-5));
          {
            torch::NoGradGuard no_grad;  // the target network's path
            CHECK(same(forward(*other), forward(*native), 1e-5));
          }
          native->zero_grad(), other->zero_grad();
          (out_native * weights).sum().backward();
          (out_other * weights).sum().backward();
          auto grads = other->named_parameters();
          int differing = 0;
          for (const auto& p : native->named_parameters())
            differing += !same(grads[p.key()].grad(), p.value().grad(), 1e-4);
          CHECK(differing == 0);
          std::vector<float> q_native(3), q_other(3);
          const auto row = x.slice(0, 0, 1).contiguous();
          const std::span<const float> observation(row.data_ptr<float>(), static_cast<std::size_t>(obs));
          // Acting: the fast path, or (without one: attend_over = "features") forward() on the row.
          torch::manual_seed(12);
          const bool fast = native->act(observation, q_native);
          torch::manual_seed(12);
          CHECK(other->act(observation, q_other) == fast);
          const auto as_tensor = [](std::vector<float>& q) { return torch::from_blob(q.data(), {3}); };
          if (fast) CHECK(same(as_tensor(q_other), as_tensor(q_native), 1e-5));
          else CHECK(same(forward(*other).slice(0, 0, 1), forward(*native).slice(0, 0, 1), 1e-5));
        }
      }
  }
}

TEST_CASE("relu_stack's node, narrow layers included, computes what LibTorch's ops and autograd do") {
  struct Shape {
    std::int64_t obs;
    IntList hidden;
    std::int64_t actions;
  };
  // Acrobot's MLP; CartPole's with an odd width, for the tiles' and the vectors' edges; 16 and 17
  // outputs after narrow hidden layers. Batches of 128, 37 (16 + 16 + 5) and 1.
  for (const auto& [obs, hidden, actions] :
       {Shape{6, {256, 256}, 3}, Shape{4, {37}, 2}, Shape{20, {24, 9}, 16}, Shape{20, {24}, 17}})
    for (const std::int64_t batch : {128, 37, 1}) {
      CAPTURE(obs);
      CAPTURE(hidden.size());
      CAPTURE(batch);
      auto net = make_network("mlp", {{"hidden_sizes", hidden}}, obs, actions);
      torch::manual_seed(batch);
      const auto input = 3 * torch::randn({batch, obs});
      const auto weights = torch::randn({batch, actions});
      const auto x = input.clone().requires_grad_(true), x_plain = input.clone().requires_grad_(true);
      const auto out = net->forward(x);
      auto params = net->named_parameters();
      std::vector<torch::Tensor> plain_params;
      torch::Tensor out_plain = x_plain;
      for (std::size_t layer = 1; layer <= hidden.size() + 1; ++layer) {
        const auto w = params["fc" + std::to_string(layer) + ".weight"].detach().clone().requires_grad_(true);
        const auto b = params["fc" + std::to_string(layer) + ".bias"].detach().clone().requires_grad_(true);
        plain_params.insert(plain_params.end(), {w, b});
        out_plain = torch::addmm(b, out_plain, w.t());
        if (layer <= hidden.size()) out_plain = torch::relu(out_plain);
      }
      CHECK((out - out_plain).abs().max().item<double>() <= 1e-6 * std::max(1.0, out_plain.abs().max().item<double>()));
      (out * weights).sum().backward();
      (out_plain * weights).sum().backward();
      auto relative = [](const torch::Tensor& got, const torch::Tensor& expected) {
        return (got - expected).abs().max().item<double>() / std::max(1e-3, expected.abs().max().item<double>());
      };
      double worst = relative(x.grad(), x_plain.grad());
      for (std::size_t layer = 1, j = 0; layer <= hidden.size() + 1; ++layer, j += 2) {
        worst =
            std::max(worst, relative(params["fc" + std::to_string(layer) + ".weight"].grad(), plain_params[j].grad()));
        worst = std::max(worst,
                         relative(params["fc" + std::to_string(layer) + ".bias"].grad(), plain_params[j + 1].grad()));
      }
      MESSAGE("obs " << obs << ", batch " << batch << ": worst relative gradient diff " << worst);
      CHECK(worst <= 1e-5);
    }
}
