// Learning with honest thresholds: the paper's CartPole config with rl-baselines3-zoo's
// gradient_steps = 128 solves CartPole-v1 (greedy mean >= 475 over 20 episodes) for at least
// 2 of 3 fixed seeds.
#include <doctest/doctest.h>

#include "../support/csv.hpp"
#include "../support/process.hpp"

using rle::test::Csv;
using rle::test::run_engine;
using rle::test::TempDir;

TEST_CASE("dqn_cartpole_zoo learns CartPole-v1") {
  TempDir out;
  int solved = 0;
  for (const char* seed : {"1", "2", "3"}) {
    const auto r = run_engine({"run", std::string(RLE_TEST_CONFIG_DIR) + "/ablations/dqn_cartpole_zoo.toml", "--seed",
                               seed, "--out", out.path().string()});
    CAPTURE(r.err);
    REQUIRE(r.code == 0);
    const Csv eval((out / "dqn_cartpole_zoo" / ("seed_" + std::string(seed)) / "eval.csv").string());
    REQUIRE(eval.size() == 20);
    double sum = 0;
    for (std::size_t i = 0; i < eval.size(); ++i) sum += eval.number(i, "return");
    MESSAGE("seed " << seed << ": greedy mean return " << sum / 20);
    solved += sum / 20 >= 475;
  }
  CHECK(solved >= 2);
}
