// engine check of a network: the shapes the trainer relies on, gradients for every parameter,
// two builds the engine can copy into each other, act() against forward(), and model files.
#include <torch/torch.h>

#include <unistd.h>
#include <filesystem>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <nlohmann/json.hpp>
#include "check/check.hpp"
#include "contracts/components.hpp"
#include "contracts/validate.hpp"
#include "setup/boundary.hpp"

#include "contracts/acting.hpp"
#include "io/json.hpp"
#include "rle/network.hpp"
#include "train/model_io.hpp"

namespace fs = std::filesystem;

namespace rle::engine {
namespace {

// The plan's network for the plan's environment, each call at the boundary.
class Probe {
 public:
  explicit Probe(const Plan& plan) : name_(plan.network.component->name) {
    const EnvSpec spec = make_environment(plan)->spec();
    obs_size_ = spec.observation.size();
    n_actions_ = spec.action.n;
    torch::manual_seed(kCheckSeed);
    net_ = make_network(plan, spec);
  }

  QNetwork& net() { return *net_; }
  std::int64_t obs_size() const { return obs_size_; }
  std::int64_t n_actions() const { return n_actions_; }
  PluginCall call(std::string_view what) const { return {Kind::network, name_, what}; }

  torch::Tensor forward(const torch::Tensor& observations) {
    const PluginCall forward = call("forward()");
    auto out = plugin_call(forward, [&] { return net_->forward(observations); });
    require(output_violation(out.sizes(), observations.size(0), n_actions_), forward);
    return out;
  }
  torch::Tensor observations(std::int64_t rows) const { return torch::randn({rows, obs_size_}); }

 private:
  std::string name_;
  std::int64_t obs_size_ = 0, n_actions_ = 0;
  std::shared_ptr<QNetwork> net_;
};

Outcome builds(const Plan& plan) {
  Probe probe(plan);
  return {Verdict::pass, fmt::format("{} parameters for {} observation values and {} actions",
                                     parameter_count(probe.net()), probe.obs_size(), probe.n_actions())};
}

Outcome shapes(const Plan& plan) {
  Probe probe(plan);
  torch::NoGradGuard no_grad;
  for (const bool train : {true, false}) {
    probe.net().train(train);
    for (const std::int64_t rows : {1, 7, 128}) {
      const auto out = probe.forward(probe.observations(rows));
      if (!torch::isfinite(out).all().item<bool>())
        return {Verdict::fail,
                fmt::format("non-finite Q-values for {} observations in {} mode", rows, train ? "train" : "eval")};
    }
  }
  return {Verdict::pass, fmt::format("[B, {}] and finite for B = 1, 7, 128 in train and eval mode", probe.n_actions())};
}

Outcome gradients(const Plan& plan) {
  Probe probe(plan);
  probe.net().train(true);
  plugin_call(probe.call("backward()"), [&] { probe.forward(probe.observations(32)).square().sum().backward(); });
  std::vector<std::string> without, non_finite;
  for (const auto& p : probe.net().named_parameters()) {
    const auto& grad = p.value().grad();
    if (!grad.defined()) without.push_back(p.key());
    else if (!torch::isfinite(grad).all().item<bool>()) non_finite.push_back(p.key());
  }
  if (!without.empty()) return {Verdict::fail, fmt::format("no gradient for {}", fmt::join(without, ", "))};
  if (!non_finite.empty())
    return {Verdict::fail, fmt::format("non-finite gradient of {}", fmt::join(non_finite, ", "))};
  return {Verdict::pass, fmt::format("{} parameters get finite gradients", probe.net().parameters().size())};
}

std::vector<std::string> layout(QNetwork& net) {
  std::vector<std::string> out;
  for (const auto& p : net.named_parameters()) out.push_back(fmt::format("{} {}", p.key(), p.value().sizes()));
  for (const auto& b : net.named_buffers()) out.push_back(fmt::format("{} {} (buffer)", b.key(), b.value().sizes()));
  return out;
}

Outcome two_builds(const Plan& plan) {
  Probe a(plan), b(plan);
  const auto la = layout(a.net()), lb = layout(b.net());
  if (la != lb)
    return {Verdict::fail, fmt::format("two builds differ in their parameters or buffers ([{}] vs [{}]): the engine "
                                       "copies the online network into the target network",
                                       fmt::join(la, ", "), fmt::join(lb, ", "))};
  return {Verdict::pass, fmt::format("the same {} named parameters and buffers", la.size())};
}

// act() of one observation against forward() of it, from the same generator state.
Outcome act_agrees(const Plan& plan) {
  Probe probe(plan);
  ActingQValues acting(probe.n_actions());
  int compared = 0;
  for (const bool train : {true, false}) {
    probe.net().train(train);
    for (int i = 0; i < 8; ++i) {
      const auto obs = probe.observations(1).contiguous();
      const std::span<const float> values(obs.data_ptr<float>(), static_cast<std::size_t>(probe.obs_size()));
      torch::manual_seed(kCheckSeed + i);
      std::vector<float> fast(static_cast<std::size_t>(probe.n_actions()));
      const bool has_fast = plugin_call(probe.call("act()"), [&] {
        c10::InferenceMode inference;
        return probe.net().act(values, fast);
      });
      if (!has_fast) continue;
      const float after_act = torch::rand({1}).item<float>();
      torch::manual_seed(kCheckSeed + i);
      const auto slow = acting(probe.net(), values, /*fast=*/false);
      const float after_forward = torch::rand({1}).item<float>();
      const char* mode = train ? "train" : "eval";
      float worst = 0;
      for (std::size_t k = 0; k < fast.size(); ++k)
        worst = std::max(worst, std::abs(fast[k] - slow[k]) / std::max(1.0f, std::abs(slow[k])));
      if (worst > 1e-6f)
        return {Verdict::fail,
                fmt::format("act() differs from forward() by {:.3g} (relative) in {} mode", worst, mode)};
      if (std::max_element(fast.begin(), fast.end()) - fast.begin() !=
          std::max_element(slow.begin(), slow.end()) - slow.begin())
        return {Verdict::fail, fmt::format("act() and forward() choose different actions in {} mode", mode)};
      if (after_act != after_forward)
        return {Verdict::fail, fmt::format("act() draws other values from LibTorch's generator than forward() in {} "
                                           "mode",
                                           mode)};
      ++compared;
    }
  }
  if (compared == 0) return {Verdict::skip, "no act() fast path (the engine calls forward())"};
  return {Verdict::pass,
          fmt::format("{} observations: within 1e-6 of forward(), same argmax and generator draws", compared)};
}

// Eval-mode outputs of `b` equal `a`'s bit for bit.
bool same_outputs(Probe& a, Probe& b) {
  torch::NoGradGuard no_grad;
  a.net().eval(), b.net().eval();
  plugin_call(a.call("clear_noise()"), [&] { a.net().clear_noise(), b.net().clear_noise(); });
  const auto obs = a.observations(16);
  return torch::equal(a.forward(obs), b.forward(obs));
}

Outcome model_round_trip(const Plan& plan) {
  Probe a(plan), json_copy(plan), file_copy(plan);
  {
    torch::NoGradGuard no_grad;  // a's weights moved off their initial values, so a copy is visible
    for (auto& p : a.net().parameters()) p.add_(torch::randn_like(p) * 0.01);
  }
  load_state_dict(json_copy.net(), parse_json(state_dict_json(a.net()), "exported state dict")["state_dict"],
                  "exported state dict");
  const fs::path file = fs::temp_directory_path() / fmt::format("rle-check-{}.pt", ::getpid());
  plugin_call(a.call("save()"), [&] { save_model(a.net(), file); });
  plugin_call(a.call("load()"), [&] { load_model(file_copy.net(), file); });
  std::error_code ec;
  fs::remove(file, ec);
  if (!same_outputs(a, json_copy)) return {Verdict::fail, "engine export then import changes the outputs"};
  if (!same_outputs(a, file_copy)) return {Verdict::fail, "a model file saved then loaded changes the outputs"};
  return {Verdict::pass, "engine export/import and model files give identical outputs"};
}

}  // namespace

void check_network(const Plan& plan, Checklist& checks) {
  checks.check(
      "builds", [&] { return builds(plan); }, /*required=*/true);
  checks.check("output shape", [&] { return shapes(plan); });
  checks.check("gradients", [&] { return gradients(plan); });
  checks.check("two builds", [&] { return two_builds(plan); });
  checks.check("act() agrees with forward()", [&] { return act_agrees(plan); });
  checks.check("export / import", [&] { return model_round_trip(plan); });
}

}  // namespace rle::engine
