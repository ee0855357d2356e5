// Learning with honest thresholds. The paper's CartPole config with rl-baselines3-zoo's
// gradient_steps = 128 (dqn_cartpole_zoo), 5 fixed seeds. DQN on CartPole oscillates: whether a
// seed's *final* greedy policy is at 500 or at 170 flips with a 1-ulp change anywhere in the
// arithmetic (measured over seeds 1-9: 3 to 6 of 9 at 500), so the test judges the set of seeds:
// every seed reaches the 500-step cap in training, and their final greedy returns average at
// least 250 (a uniformly random policy averages about 22).
#include <doctest/doctest.h>

#include <algorithm>

#include "../support/process.hpp"
#include "io/csv.hpp"

using Csv = rle::engine::CsvTable;
using rle::test::run_engine;
using rle::test::TempDir;

TEST_CASE("dqn_cartpole_zoo learns CartPole-v1") {
  TempDir out;
  const auto r = run_engine({"sweep", std::string(RLE_TEST_CONFIG_DIR) + "/ablations/dqn_cartpole_zoo.toml", "--seeds",
                             "1,2,3,4,5", "--jobs", "2", "--out", out.path().string()});
  CAPTURE(r.err);
  REQUIRE(r.code == 0);
  double total = 0;
  for (const char* seed : {"1", "2", "3", "4", "5"}) {
    const auto dir = out / "dqn_cartpole_zoo" / ("seed_" + std::string(seed));
    const Csv eval((dir / "eval.csv").string()), episodes((dir / "episodes.csv").string());
    REQUIRE(eval.size() == 20);
    double sum = 0, best = 0;
    for (std::size_t i = 0; i < eval.size(); ++i) sum += eval.number(i, "return");
    for (std::size_t i = 0; i < episodes.size(); ++i) best = std::max(best, episodes.number(i, "return"));
    MESSAGE("seed " << std::string(seed) << ": best training return " << best << ", final greedy mean return "
                    << sum / 20);
    CHECK(best == 500);
    total += sum / 20;
  }
  MESSAGE("mean final greedy return over 5 seeds: " << total / 5);
  CHECK(total / 5 >= 250);
}

// The DQN family's replay plugins on the same setting: proportional prioritized replay with 3-step
// returns (rainbow_dqn_cartpole_zoo_prioritized_n_step) solves CartPole, Gymnasium's threshold of
// a greedy mean return of 475, on at least 2 of 3 seeds (measured over seeds 1-9: 6 of 9, the
// others at 378-460; every seed reaches 500 in training).
TEST_CASE("prioritized replay with 3-step returns solves CartPole-v1 on 2 of 3 seeds") {
  TempDir out;
  const std::string name = "rainbow_dqn_cartpole_zoo_prioritized_n_step";
  const auto r = run_engine({"sweep", std::string(RLE_TEST_CONFIG_DIR) + "/ablations/" + name + ".toml", "--seeds",
                             "1,2,3", "--jobs", "2", "--out", out.path().string()});
  CAPTURE(r.err);
  REQUIRE(r.code == 0);
  int solved = 0;
  for (const char* seed : {"1", "2", "3"}) {
    const Csv eval((out / name / ("seed_" + std::string(seed)) / "eval.csv").string());
    REQUIRE(eval.size() == 20);
    double sum = 0;
    for (std::size_t i = 0; i < eval.size(); ++i) sum += eval.number(i, "return");
    MESSAGE("seed " << std::string(seed) << ": final greedy mean return " << sum / 20);
    solved += sum / 20 >= 475;
  }
  CHECK(solved >= 2);
}
