// The DQN family's replay and exploration components: n-step transitions, prioritized replay on
// a sum tree, Boltzmann exploration and the exponential schedule, built from their plugin files
// (and the sum tree and the n-step fold from their headers).
#include <doctest/doctest.h>

#include <cmath>
#include <map>

#include "../../plugins/replay/sum_tree.hpp"
#include "../support/plugins.hpp"
#include "rle/explorer.hpp"
#include "rle/replay.hpp"

using namespace rle;
using engine::Kind;
using test::make;

namespace {

// Step x of an episode: observation (x, -x), action x, reward r, next observation (x + 1, -x - 1).
void add(ReplayBuffer& buffer, float x, double reward, bool terminated = false, bool truncated = false) {
  const float obs[2] = {x, -x}, next[2] = {x + 1, -x - 1};
  buffer.add({obs, static_cast<std::int64_t>(x), reward, next, terminated, truncated});
}

struct Stored {
  float next;  // next observation's first value
  float reward, discount;
};

// Every stored transition, by its first observation value, read back through sampling (uniform
// with replacement: enough draws see every slot).
std::map<float, Stored> stored(ReplayBuffer& buffer) {
  Generator rng(3);
  Batch batch;
  buffer.sample(4096, rng, batch);
  std::map<float, Stored> out;
  for (std::int64_t b = 0; b < batch.size; ++b)
    out[batch.observations[2 * b]] = {batch.next_observations[2 * b], batch.rewards[b], batch.discounts[b]};
  return out;
}

}  // namespace

TEST_CASE("n_step: returns and discounts at termination, at truncation (both settings) and across the ring's wrap") {
  const double g = 0.5;
  auto buffer = make<ReplayFactory>(
      Kind::replay, "n_step", {{"buffer_size", std::int64_t{100}}, {"n", std::int64_t{3}}}, ReplayContext{2, g, 1000});
  // An episode of 5 steps, rewards 1, 2, 3, 4, 5, that terminates.
  for (int t = 0; t < 5; ++t) add(*buffer, static_cast<float>(t), t + 1.0, t == 4);
  CHECK(buffer->size() == 5);
  auto s = stored(*buffer);
  REQUIRE(s.size() == 5);
  // Full windows: 3 rewards, bootstrap from s_{t+3} with g^3.
  CHECK(s[0].reward == doctest::Approx(1 + g * 2 + g * g * 3));
  CHECK(s[0].next == 3);
  CHECK(s[0].discount == doctest::Approx(g * g * g));
  CHECK(s[1].reward == doctest::Approx(2 + g * 3 + g * g * 4));
  CHECK(s[1].next == 4);
  // Windows that reach the terminal step: the rest of the episode, no bootstrap.
  CHECK(s[2].reward == doctest::Approx(3 + g * 4 + g * g * 5));
  CHECK(s[2].discount == 0);
  CHECK(s[3].reward == doctest::Approx(4 + g * 5));
  CHECK(s[3].discount == 0);
  CHECK(s[4].reward == doctest::Approx(5));
  CHECK(s[4].discount == 0);
  CHECK(s[4].next == 5);

  // Truncated after 2 steps with bootstrap_on_truncation: the trainer leaves terminated false, so
  // the short windows bootstrap from the episode's last observation with g^m.
  auto truncated = make<ReplayFactory>(
      Kind::replay, "n_step", {{"buffer_size", std::int64_t{10}}, {"n", std::int64_t{3}}}, ReplayContext{2, g, 1000});
  add(*truncated, 10, 1);
  add(*truncated, 11, 2, false, true);
  s = stored(*truncated);
  REQUIRE(s.size() == 2);
  CHECK(s[10].reward == doctest::Approx(1 + g * 2));
  CHECK(s[10].discount == doctest::Approx(g * g));
  CHECK(s[10].next == 12);
  CHECK(s[11].discount == doctest::Approx(g));
  // Without bootstrap_on_truncation the trainer marks the truncation terminated: discount 0.
  auto cut = make<ReplayFactory>(Kind::replay, "n_step", {{"buffer_size", std::int64_t{10}}, {"n", std::int64_t{3}}},
                                 ReplayContext{2, g, 1000});
  add(*cut, 10, 1);
  add(*cut, 11, 2, true, true);
  s = stored(*cut);
  CHECK(s[10].discount == 0);
  CHECK(s[11].discount == 0);

  // The ring: capacity 4, two episodes of 3 steps (6 transitions): the first two are gone, and a
  // transition written over an old slot is whole.
  auto ring = make<ReplayFactory>(Kind::replay, "n_step", {{"buffer_size", std::int64_t{4}}, {"n", std::int64_t{2}}},
                                  ReplayContext{2, g, 1000});
  for (int t = 0; t < 3; ++t) add(*ring, static_cast<float>(t), 1, t == 2);
  for (int t = 20; t < 23; ++t) add(*ring, static_cast<float>(t), 1, false, t == 22);
  CHECK(ring->size() == 4);
  s = stored(*ring);
  REQUIRE(s.size() == 4);
  CHECK_FALSE(s.contains(0));
  CHECK_FALSE(s.contains(1));
  CHECK(s[2].discount == 0);
  CHECK(s[20].reward == doctest::Approx(1 + g));
  CHECK(s[20].next == 22);
  CHECK(s[20].discount == doctest::Approx(g * g));
  CHECK(s[22].discount == doctest::Approx(g));  // truncated, bootstrapped
}

TEST_CASE("n_step with n = 1 stores what uniform stores") {
  auto one = make<ReplayFactory>(Kind::replay, "n_step", {{"buffer_size", std::int64_t{8}}, {"n", std::int64_t{1}}},
                                 ReplayContext{2, 0.9, 100});
  auto uniform =
      make<ReplayFactory>(Kind::replay, "uniform", {{"buffer_size", std::int64_t{8}}}, ReplayContext{2, 0.9, 100});
  for (int t = 0; t < 12; ++t)
    add(*one, static_cast<float>(t), t, t % 5 == 4), add(*uniform, static_cast<float>(t), t, t % 5 == 4);
  Generator r1(4), r2(4);
  Batch a, b;
  one->sample(64, r1, a), uniform->sample(64, r2, b);
  CHECK(a.observations == b.observations);
  CHECK(a.rewards == b.rewards);
  CHECK(a.discounts == b.discounts);
  CHECK(a.indices == b.indices);
}

TEST_CASE("sum tree: totals after sets and updates, and the leaf of a running sum") {
  buffers::SumTree tree(5);  // 8 leaves, 3 unused
  for (int i = 0; i < 5; ++i) tree.set(i, i + 1.0);
  CHECK(tree.total() == 15);
  tree.set(2, 0.5);
  CHECK(tree.total() == 12.5);
  // Prefix sums: [0, 1) -> 0, [1, 3) -> 1, [3, 3.5) -> 2, [3.5, 7.5) -> 3, [7.5, 12.5) -> 4.
  CHECK(tree.find(0) == 0);
  CHECK(tree.find(0.999) == 0);
  CHECK(tree.find(1) == 1);
  CHECK(tree.find(3.25) == 2);
  CHECK(tree.find(3.5) == 3);
  CHECK(tree.find(12.49) == 4);
  CHECK(tree.find(12.5) == 4);  // at the total (rounding): the last leaf with a priority
  CHECK(tree.find(1e9) == 4);
  buffers::SumTree rebuilt(5);
  const auto leaves = tree.leaves(5);
  for (int i = 0; i < 5; ++i) rebuilt.set(i, leaves[static_cast<std::size_t>(i)]);
  CHECK(rebuilt.total() == tree.total());
}

TEST_CASE("prioritized replay: sampling in proportion to priority^alpha, importance weights, beta's annealing") {
  const std::int64_t total_steps = 1000;
  auto buffer = make<ReplayFactory>(Kind::replay, "prioritized",
                                    {{"buffer_size", std::int64_t{4}}, {"alpha", 0.5}, {"beta0", 0.4}, {"eps", 0.0001}},
                                    ReplayContext{2, 0.9, total_steps});
  for (int t = 0; t < 4; ++t) add(*buffer, static_cast<float>(t), 0);
  Generator rng(7);
  Batch batch;
  buffer->sample(4, rng, batch);
  // New transitions at the largest priority so far (1): equal weights.
  for (float w : batch.weights) CHECK(w == 1.0f);
  // |TD errors| 0.9999, 3.9999, 8.9999, 15.9999: p + eps = 1, 4, 9, 16; p^alpha = 1, 2, 3, 4.
  const std::int64_t slots[4] = {0, 1, 2, 3};
  const float errors[4] = {0.9999f, -3.9999f, 8.9999f, -15.9999f};
  buffer->update_priorities(slots, errors);
  std::map<std::int64_t, int> counts;
  const int draws = 20000;
  for (int k = 0; k < draws / 4; ++k) {
    buffer->sample(4, rng, batch);
    for (auto i : batch.indices) ++counts[i];
  }
  for (std::int64_t i = 0; i < 4; ++i) {
    const double p = (i + 1) / 10.0, expected = draws * p, sd = std::sqrt(draws * p * (1 - p));
    CAPTURE(i);
    CHECK(std::abs(counts[i] - expected) < 5 * sd);  // the stratified draws vary less than this
  }
  // Weights at beta (4 steps of 1000 taken): w_b = (N P_b)^-beta / max over the batch, P = 0.1,
  // 0.2, 0.3, 0.4 for slots 0..3, N = 4.
  buffer->sample(4, rng, batch);
  const double beta = 0.4 + (1 - 0.4) * 4.0 / total_steps;
  auto raw = [&](std::int64_t slot) { return std::pow(4 * (slot + 1) / 10.0, -beta); };
  double largest = 0;
  for (auto i : batch.indices) largest = std::max(largest, raw(i));
  for (std::int64_t b = 0; b < 4; ++b)
    CHECK(batch.weights[b] == doctest::Approx(raw(batch.indices[b]) / largest).epsilon(1e-6));
  // One stratified batch of 4 over masses 1, 2, 3, 4: segments [0, 2.5), [2.5, 5), [5, 7.5),
  // [7.5, 10): slots 0 or 1, then 1 or 2, then 2 or 3, then 3.
  buffer->sample(4, rng, batch);
  CHECK(batch.indices[0] <= 1);
  CHECK(batch.indices[3] == 3);
  const double w_max = *std::max_element(batch.weights.begin(), batch.weights.end());
  CHECK(w_max == 1.0);
}

TEST_CASE("prioritized replay: beta from beta0 at the start to 1 at total_timesteps, linearly") {
  // Two transitions of priorities 1 and 4 (alpha 0.6): in a batch that holds both, the ratio of
  // their weights is (P1 / P0)^beta = 4^(0.6 beta). Progress is the 2 steps added over total.
  auto beta_after_two_of = [](std::int64_t total) {
    auto buffer = make<ReplayFactory>(Kind::replay, "prioritized", {{"buffer_size", std::int64_t{4}}, {"beta0", 0.2}},
                                      ReplayContext{2, 0.9, total});
    add(*buffer, 0, 0), add(*buffer, 1, 0);
    const std::int64_t slots[2] = {0, 1};
    const float errors[2] = {1.0f - 1e-6f, 4.0f - 1e-6f};
    buffer->update_priorities(slots, errors);
    Generator rng(1);
    Batch batch;
    do buffer->sample(2, rng, batch);
    while (batch.indices[0] != 0);  // the second segment's draw is always slot 1
    return std::log(batch.weights[0] / batch.weights[1]) / std::log(std::pow(4.0, 0.6));
  };
  CHECK(beta_after_two_of(2'000'000) == doctest::Approx(0.2).epsilon(1e-4));  // the start
  CHECK(beta_after_two_of(4) == doctest::Approx(0.6).epsilon(1e-4));          // the middle
  CHECK(beta_after_two_of(2) == doctest::Approx(1.0).epsilon(1e-4));          // the end
}

TEST_CASE("prioritized replay: bad priority updates are errors naming the buffer") {
  auto buffer =
      make<ReplayFactory>(Kind::replay, "prioritized", {{"buffer_size", std::int64_t{4}}}, ReplayContext{2, 0.9, 10});
  add(*buffer, 0, 0);
  const std::int64_t outside[1] = {3};
  const float error[1] = {1};
  CHECK_THROWS_WITH(buffer->update_priorities(outside, error),
                    doctest::Contains("prioritized replay: priority update of slot 3"));
  const std::int64_t slot[1] = {0};
  const float nan[1] = {std::nanf("")};
  CHECK_THROWS_WITH(buffer->update_priorities(slot, nan), doctest::Contains("prioritized replay"));
}

TEST_CASE("boltzmann: action frequencies are softmax(Q / T), the temperature on its schedule") {
  auto explorer = make<ExplorerFactory>(
      Kind::explorer, "boltzmann",
      {{"exploration_initial_temperature", 2.0}, {"exploration_final_temperature", 0.5}, {"exploration_fraction", 0.5}},
      ExplorerContext{1000, 3});
  CHECK(explorer->value(0) == doctest::Approx(2.0));
  CHECK(explorer->value(250) == doctest::Approx(1.25));
  CHECK(explorer->value(500) == doctest::Approx(0.5));
  CHECK(explorer->value(999) == doctest::Approx(0.5));
  CHECK(explorer->value_name() == "temperature");
  const float q[3] = {0.0f, 1.0f, 2.0f};
  const QValues values = [&] { return std::span<const float>(q, 3); };
  for (const auto& [step, t] : {std::pair{0, 2.0}, std::pair{600, 0.5}}) {
    Generator rng(5);
    int counts[3] = {};
    const int draws = 30000;
    for (int k = 0; k < draws; ++k) ++counts[explorer->act(values, step, rng)];
    const double z = std::exp(0 / t) + std::exp(1 / t) + std::exp(2 / t);
    for (int a = 0; a < 3; ++a) {
      const double p = std::exp(a / t) / z;
      CAPTURE(step);
      CAPTURE(a);
      CHECK(std::abs(counts[a] - draws * p) < 5 * std::sqrt(draws * p * (1 - p)));
    }
  }
}

TEST_CASE("epsilon_greedy's exponential schedule: the log of epsilon falls linearly; greedy is argmax") {
  auto explorer = make<ExplorerFactory>(Kind::explorer, "epsilon_greedy",
                                        {{"exploration_schedule", std::string("exponential")},
                                         {"exploration_initial_eps", 1.0},
                                         {"exploration_final_eps", 0.01},
                                         {"exploration_fraction", 0.5}},
                                        ExplorerContext{1000, 3});
  CHECK(explorer->value(0) == doctest::Approx(1.0));
  CHECK(explorer->value(250) == doctest::Approx(0.1));
  CHECK(explorer->value(500) == doctest::Approx(0.01));
  CHECK(explorer->value(900) == doctest::Approx(0.01));
  CHECK_THROWS_WITH(
      make<ExplorerFactory>(Kind::explorer, "epsilon_greedy",
                            {{"exploration_schedule", std::string("exponential")}, {"exploration_final_eps", 0.0}},
                            ExplorerContext{1000, 3}),
      doctest::Contains("exploration_schedule = \"exponential\" needs"));
  auto greedy = make<ExplorerFactory>(Kind::explorer, "greedy", {}, ExplorerContext{1000, 3});
  const float q[3] = {0.5f, 2.0f, 1.0f};
  Generator rng(1);
  for (int k = 0; k < 10; ++k) CHECK(greedy->act([&] { return std::span<const float>(q, 3); }, k, rng) == 1);
}
