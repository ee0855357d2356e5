// The tables the engine reads itself: [experiment], [agent], and [env]'s time limit beside the
// environment plugin's keys. Each key is declared once, in engine_tables.cpp: its name, default,
// doc and range, and the member of the table's struct that holds its value. resolve() checks a
// config against keys(); the engine reads the struct, never a key by its name, so that renaming a
// key cannot compile on one side only.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "rle/config.hpp"

namespace rle::engine {

struct ExperimentConfig {
  std::string name;   // empty: the config file's stem (Plan::name())
  std::string label;  // empty: the name (Plan::label())
  std::int64_t seed = 0, total_timesteps = 0, eval_episodes = 0, eval_freq = 0, eval_freq_episodes = 0;
  double progress_interval = 0;
  std::int64_t checkpoint_interval = 0;
};

// The DQN's hyperparameters (SB3's names and defaults, but the paper's MSE loss).
struct AgentConfig {
  double learning_rate = 0, adam_eps = 0;
  std::int64_t batch_size = 0;
  double gamma = 0, tau = 0;
  std::int64_t train_freq = 0, gradient_steps = 0, learning_starts = 0, target_update_interval = 0;
  double max_grad_norm = 0;
  std::string loss;        // "mse" or "huber"
  std::string best_model;  // "train_episode" or "eval"
  bool double_q = false, bootstrap_on_truncation = false, skip_nonfinite_updates = false, fast_act = false,
       eval_mode = false;

  bool huber() const { return loss == "huber"; }
  bool best_by_eval() const { return best_model == "eval"; }
};

// [env] keys the engine applies to any environment.
struct EnvLimits {
  std::int64_t max_episode_steps = 0;  // 0: the environment's own default
};

// A table's keys, in declaration order, each bound to a member of Struct.
template <class Struct>
class KeyTable {
 public:
  // Declares a key whose value `member` holds; the default has the member's type. Returns the key,
  // for its range: add(...).min(1).
  template <class T>
  Key& add(std::string name, T Struct::*member, std::type_identity_t<T> default_value, std::string doc) {
    keys_.emplace_back(name, Value(std::move(default_value)), std::move(doc));
    readers_.push_back([member, name](const ConfigView& view, Struct& out) { out.*member = read_as<T>(view, name); });
    writers_.push_back([member, name](const Struct& in) { return std::pair<std::string, Value>(name, in.*member); });
    return keys_.back();
  }
  const Keys& keys() const { return keys_; }
  // The struct of a view bound against keys().
  Struct read(const ConfigView& view) const {
    Struct out;
    for (const auto& read_one : readers_) read_one(view, out);
    return out;
  }
  // Every key with its value in `in`, in declaration order (as ConfigView::values()).
  std::vector<std::pair<std::string, Value>> values(const Struct& in) const {
    std::vector<std::pair<std::string, Value>> out;
    for (const auto& write_one : writers_) out.push_back(write_one(in));
    return out;
  }

 private:
  template <class T>
  static T read_as(const ConfigView& view, const std::string& key) {
    if constexpr (std::is_same_v<T, bool>) return view.get_bool(key);
    else if constexpr (std::is_same_v<T, std::int64_t>) return view.get_int(key);
    else if constexpr (std::is_same_v<T, double>) return view.get_double(key);
    else if constexpr (std::is_same_v<T, std::string>) return view.get_string(key);
    else return view.get_ints(key);
  }

  Keys keys_;
  std::vector<std::function<void(const ConfigView&, Struct&)>> readers_;
  std::vector<std::function<std::pair<std::string, Value>(const Struct&)>> writers_;
};

const KeyTable<ExperimentConfig>& experiment_table();
const KeyTable<AgentConfig>& agent_table();
const KeyTable<EnvLimits>& env_limits_table();

}  // namespace rle::engine
