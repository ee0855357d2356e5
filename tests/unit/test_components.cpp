// The uniform replay buffer and epsilon-greedy explorer, built from their plugin files.
#include <doctest/doctest.h>

#include <cmath>

#include "../support/plugins.hpp"
#include "rle/explorer.hpp"
#include "rle/replay.hpp"

using namespace rle;
using engine::Kind;
using test::make;

TEST_CASE("uniform replay: discounts, ring overwrite and reproducible sampling") {
  auto buffer = make<ReplayFactory>(Kind::replay, "uniform", {{"buffer_size", std::int64_t{3}}}, ReplayContext{2, 0.9});
  CHECK(buffer->size() == 0);
  Generator rng(1);
  Batch batch;
  CHECK_THROWS(buffer->sample(4, rng, batch));

  auto add = [&](float x, bool terminated, bool truncated) {
    const float obs[2] = {x, -x}, next[2] = {x + 1, -x - 1};
    buffer->add({obs, static_cast<std::int64_t>(x), x * 10, next, terminated, truncated});
  };
  add(0, false, false);
  add(1, true, false);
  add(2, false, true);
  CHECK(buffer->size() == 3);
  buffer->sample(64, rng, batch);
  REQUIRE(batch.size == 64);
  for (std::int64_t b = 0; b < 64; ++b) {
    const float x = batch.observations[2 * b];
    CHECK(batch.observations[2 * b + 1] == -x);
    CHECK(batch.next_observations[2 * b] == x + 1);
    CHECK(batch.actions[b] == static_cast<std::int64_t>(x));
    CHECK(batch.rewards[b] == x * 10);
    // Terminated: no bootstrap. Truncated alone still bootstraps with gamma.
    CHECK(batch.discounts[b] == doctest::Approx(x == 1 ? 0.0 : 0.9));
    CHECK(batch.weights[b] == 1.0f);
  }

  add(3, false, false);  // overwrites the oldest (x = 0)
  CHECK(buffer->size() == 3);
  bool saw_zero = false, saw_three = false;
  buffer->sample(256, rng, batch);
  for (std::int64_t b = 0; b < 256; ++b) {
    saw_zero |= batch.observations[2 * b] == 0;
    saw_three |= batch.observations[2 * b] == 3;
  }
  CHECK_FALSE(saw_zero);
  CHECK(saw_three);

  Generator r1(9), r2(9);
  Batch b1, b2;
  buffer->sample(16, r1, b1);
  buffer->sample(16, r2, b2);
  CHECK(b1.indices == b2.indices);

  const float short_obs[1] = {0};
  CHECK_THROWS(buffer->add({short_obs, 0, 0, short_obs, false, false}));
}

TEST_CASE("epsilon-greedy follows SB3's linear schedule") {
  auto explorer = make<ExplorerFactory>(
      Kind::explorer, "epsilon_greedy",
      {{"exploration_fraction", 0.1}, {"exploration_initial_eps", 1.0}, {"exploration_final_eps", 0.05}},
      ExplorerContext{1000, 3});
  CHECK(explorer->value_name() == "epsilon");
  CHECK(explorer->value(0) == 1.0);
  CHECK(explorer->value(50) == doctest::Approx(0.525));
  CHECK(explorer->value(100) == doctest::Approx(0.05));
  CHECK(explorer->value(999) == doctest::Approx(0.05));
}

TEST_CASE("epsilon-greedy: greedy at epsilon 0, uniform at epsilon 1, Q computed only when needed") {
  auto greedy = make<ExplorerFactory>(Kind::explorer, "epsilon_greedy",
                                      {{"exploration_initial_eps", 0.0}, {"exploration_final_eps", 0.0}},
                                      ExplorerContext{100, 3});
  const float q[3] = {0.1f, 0.7f, 0.2f};
  int calls = 0;
  const QValues q_values = [&] {
    ++calls;
    return std::span<const float>(q);
  };
  Generator rng(3);
  for (int i = 0; i < 10; ++i) CHECK(greedy->act(q_values, i, rng) == 1);
  CHECK(calls == 10);

  auto random = make<ExplorerFactory>(Kind::explorer, "epsilon_greedy",
                                      {{"exploration_initial_eps", 1.0}, {"exploration_final_eps", 1.0}},
                                      ExplorerContext{100, 3});
  calls = 0;
  std::array<int, 3> counts{};
  for (int i = 0; i < 3000; ++i) ++counts[random->act(q_values, i, rng)];
  CHECK(calls == 0);
  for (int c : counts) CHECK(c > 850);
}

TEST_CASE("unknown components: available names and a did-you-mean") {
  CHECK_THROWS_WITH(test::registry().find(Kind::network, "mpl"),
                    "unknown network plugin 'mpl' (did you mean 'mlp'?); available: mlp, tqn");
  CHECK_THROWS_WITH(test::registry().find(Kind::network, "cartpole"),
                    "unknown network plugin 'cartpole'; 'cartpole' is an environment plugin; available: mlp, tqn");
}
