// CartPole-v1 and Acrobot-v1 against trajectories recorded from Gymnasium 0.29.1 itself
// (../shared/reference): every observation bit, reward, flag and float64 state.
#include <doctest/doctest.h>

#include <bit>
#include <cmath>

#include "../support/csv.hpp"
#include "../support/plugins.hpp"

using rle::test::Csv;
using rle::test::make_env;

namespace {

const std::string kReference = RLE_TEST_REFERENCE_DIR;
constexpr int kTimeLimit = 500;  // CartPole-v1's and Acrobot-v1's TimeLimit

// Distance in float32 units in the last place.
std::int64_t ulps(float a, float b) {
  auto key = [](float x) {
    const auto i = std::bit_cast<std::int32_t>(x);
    return i < 0 ? std::int64_t{std::numeric_limits<std::int32_t>::min()} - i : std::int64_t{i};
  };
  return std::abs(key(a) - key(b));
}

void check_obs(const Csv& csv, std::size_t row, std::span<const float> obs, std::int64_t tolerance_ulps = 0) {
  for (std::size_t i = 0; i < obs.size(); ++i) {
    const float expected = static_cast<float>(csv.number(row, "obs_" + std::to_string(i)));
    INFO("obs_" << i << " expected " << expected << " got " << obs[i]);
    CHECK(ulps(obs[i], expected) <= tolerance_ulps);
  }
}

// The explicit-initial-state cases: reset(seed=0), set the state, replay the actions.
void replay_cases(const std::string& env_name, const std::string& prefix) {
  const Csv cases(kReference + "/" + prefix + "_cases.csv");
  const Csv steps(kReference + "/" + prefix + "_trajectories.csv");
  REQUIRE(cases.size() > 0);
  std::size_t row = 0, replayed = 0;
  for (std::size_t c = 0; c < cases.size(); ++c) {
    const std::string id = cases.at(c, "case_id");
    CAPTURE(id);
    auto env = make_env(env_name);
    env->reset(0);
    std::vector<double> init;
    for (int i = 0; i < 4; ++i) init.push_back(cases.number(c, "init_state_" + std::to_string(i)));
    while (row < steps.size() && steps.at(row, "case_id") != id) ++row;
    REQUIRE(row < steps.size());
    REQUIRE(steps.integer(row, "t") == 0);
    check_obs(steps, row, env->set_state(init));
    double episode_return = 0;
    std::int64_t t = 0;
    for (++row; row < steps.size() && steps.at(row, "case_id") == id; ++row) {
      t = steps.integer(row, "t");
      CAPTURE(t);
      const auto s = env->step(steps.integer(row, "action"));
      episode_return += s.reward;
      check_obs(steps, row, s.observation);
      CHECK(s.reward == steps.number(row, "reward"));
      CHECK(s.terminated == (steps.integer(row, "terminated") == 1));
      CHECK((t >= kTimeLimit) == (steps.integer(row, "truncated") == 1));
      const auto state = env->state();
      for (int i = 0; i < 4; ++i) CHECK(state[i] == steps.number(row, "state_" + std::to_string(i)));
    }
    CHECK(t == cases.integer(c, "n_steps"));
    CHECK(episode_return == cases.number(c, "episode_return"));
    ++replayed;
  }
  CHECK(replayed == cases.size());
}

// Seeded episodes: episode 0 is reset(seed=seed), episode 1 reset() continuing the stream.
void replay_seeded(const std::string& env_name, const std::string& prefix, std::int64_t reset_obs_ulps) {
  const Csv steps(kReference + "/" + prefix + "_seeded.csv");
  REQUIRE(steps.size() > 0);
  std::unique_ptr<rle::Environment> env;
  std::string current_seed;
  std::size_t episodes = 0;
  for (std::size_t row = 0; row < steps.size(); ++row) {
    const auto seed = steps.at(row, "seed");
    const auto episode = steps.integer(row, "episode");
    const auto t = steps.integer(row, "t");
    CAPTURE(seed);
    CAPTURE(episode);
    CAPTURE(t);
    if (t == 0) {
      if (seed != current_seed) env = make_env(env_name), current_seed = seed;
      auto obs = episode == 0 ? env->reset(std::stoull(seed)) : env->reset(std::nullopt);
      check_obs(steps, row, obs, reset_obs_ulps);
      ++episodes;
      continue;
    }
    const auto s = env->step(steps.integer(row, "action"));
    check_obs(steps, row, s.observation);
    CHECK(s.reward == steps.number(row, "reward"));
    CHECK(s.terminated == (steps.integer(row, "terminated") == 1));
    CHECK((t >= kTimeLimit) == (steps.integer(row, "truncated") == 1));
  }
  CHECK(episodes >= 2);
}

}  // namespace

TEST_CASE("CartPole-v1: explicit initial states replay bit-exactly") { replay_cases("cartpole", "cartpole"); }
TEST_CASE("CartPole-v1: seeded episodes replay bit-exactly") { replay_seeded("cartpole", "cartpole", 0); }
TEST_CASE("Acrobot-v1: explicit initial states replay bit-exactly") { replay_cases("acrobot", "acrobot"); }
// Gymnasium computes Acrobot's reset observation with numpy's float32 trigonometry; one ULP there.
TEST_CASE("Acrobot-v1: seeded episodes replay bit-exactly") { replay_seeded("acrobot", "acrobot", 1); }

TEST_CASE("environments are deterministic given the reset seed and the actions") {
  for (const char* name : {"cartpole", "acrobot"}) {
    CAPTURE(name);
    auto a = make_env(name), b = make_env(name);
    const auto n = a->spec().action.n;
    for (std::uint64_t seed : {0ull, 7ull, 1693526400ull}) {
      auto oa = a->reset(seed);
      std::vector<float> first(oa.begin(), oa.end());
      auto ob = b->reset(seed);
      CHECK(std::equal(first.begin(), first.end(), ob.begin()));
      for (int t = 0; t < 300; ++t) {
        const auto sa = a->step(t % n), sb = b->step(t % n);
        CHECK(std::equal(sa.observation.begin(), sa.observation.end(), sb.observation.begin()));
        CHECK(sa.reward == sb.reward);
        CHECK(sa.terminated == sb.terminated);
        if (sa.terminated) break;
      }
    }
  }
}

TEST_CASE("specs and invalid actions") {
  auto cartpole = make_env("cartpole");
  CHECK(cartpole->spec().id == "CartPole-v1");
  CHECK(cartpole->spec().observation.size() == 4);
  CHECK(cartpole->spec().action.n == 2);
  CHECK(cartpole->spec().max_episode_steps == 500);
  CHECK(cartpole->spec().reward_threshold == 475.0);
  cartpole->reset(1);
  CHECK_THROWS_WITH(cartpole->step(2), "CartPole-v1: action 2 is not in Discrete(2)");

  auto acrobot = make_env("acrobot");
  CHECK(acrobot->spec().id == "Acrobot-v1");
  CHECK(acrobot->spec().observation.size() == 6);
  CHECK(acrobot->spec().action.n == 3);
  CHECK(acrobot->spec().reward_threshold == -100.0);
  acrobot->reset(1);
  CHECK_THROWS_WITH(acrobot->step(-1), "Acrobot-v1: action -1 is not in Discrete(3)");
  CHECK_THROWS(acrobot->set_state(std::vector<double>{1.0}));
}
