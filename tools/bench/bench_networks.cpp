// Milliseconds per forward pass (batch 1, acting) and per training step (forward, backward and
// Adam at the paper's batch 128) of each network plugin. Figures only.
#include <torch/torch.h>

#include <chrono>
#include <cstdio>

#include "registry.hpp"
#include "trainer.hpp"
#include "rle/network.hpp"

using namespace rle;
using namespace rle::engine;

namespace {

template <class F>
double milliseconds_per_call(int calls, F f) {
  f();  // warm-up
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < calls; ++i) f();
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count() / calls;
}

}  // namespace

int main() {
  configure_torch(1);
  Registry registry(plugin_search_path({}, {}));
  for (const auto& component : registry.components()) {
    if (component.kind != Kind::network) continue;
    auto net = factory<NetworkFactory>(component).make(ConfigView("network", component.factory->keys(), {}),
                                                       NetworkContext{6, 3});
    torch::optim::Adam adam(net->parameters(), 6.3e-4);
    const auto one = torch::randn({1, 6}), batch = torch::randn({128, 6});
    net->eval();
    const double act = milliseconds_per_call(500, [&] {
      c10::InferenceMode guard;
      net->forward(one);
    });
    net->train();
    const double train = milliseconds_per_call(100, [&] {
      auto loss = net->forward(batch).pow(2).mean();
      adam.zero_grad();
      loss.backward();
      adam.step();
    });
    std::printf("%-8s act (batch 1) %.3f ms   train step (batch 128) %.3f ms\n", component.name.c_str(), act, train);
  }
}
