// Building network plugins through the engine's registry, and the tensors of reference files.
#pragma once

#include <torch/torch.h>

#include <map>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "contracts/components.hpp"
#include "io/json.hpp"
#include "plugins.hpp"
#include "rle/network.hpp"

namespace rle::test {

inline std::shared_ptr<QNetwork> make_network(const std::string& name, const std::map<std::string, Value>& config = {},
                                              std::int64_t obs = 6, std::int64_t actions = 3,
                                              const engine::Registry& plugins = registry()) {
  const auto& component = plugins.find(engine::Kind::network, name);
  return engine::factory<NetworkFactory>(component).make(ConfigView("network", component.factory->keys(), config),
                                                         NetworkContext{obs, actions});
}

// to's parameters set to from's, by name.
inline void copy_parameters(const QNetwork& from, QNetwork& to) {
  torch::NoGradGuard no_grad;
  auto target = to.named_parameters();
  for (const auto& p : from.named_parameters()) target[p.key()].copy_(p.value());
}

// A JSON array of rows as a float32 matrix.
inline torch::Tensor matrix(const engine::Json& rows) {
  std::vector<float> data;
  for (const auto& row : rows)
    for (const auto& x : row) data.push_back(static_cast<float>(x.get<double>()));
  const auto n = static_cast<std::int64_t>(rows.size());
  return torch::from_blob(data.data(), {n, static_cast<std::int64_t>(data.size()) / n}, torch::kFloat32).clone();
}

}  // namespace rle::test
