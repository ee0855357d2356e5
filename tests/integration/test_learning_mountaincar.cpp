// Learning MountainCar-v0 with rl-baselines3-zoo's DQN settings (configs/dqn_mountaincar.toml), 3
// fixed seeds: the final model's greedy mean over 20 episodes must reach Gymnasium's reward
// threshold, -110, on at least 2 of them (the zoo's benchmark: -100.8 +- 9.9 for its one agent).
// Measured for seeds 1-6: -102.9, -99.4, -107.9, -154.2, -103.6, -105.2; a uniformly random
// policy never reaches the goal (-200).
#include <doctest/doctest.h>

#include "../support/process.hpp"
#include "io/csv.hpp"

using Csv = rle::engine::CsvTable;
using rle::test::run_engine;
using rle::test::TempDir;

TEST_CASE("dqn_mountaincar learns MountainCar-v0") {
  TempDir out;
  const auto r = run_engine({"sweep", std::string(RLE_TEST_CONFIG_DIR) + "/dqn_mountaincar.toml", "--seeds", "1,2,3",
                             "--jobs", "2", "--out", out.path().string()});
  CAPTURE(r.err);
  REQUIRE(r.code == 0);
  int solved = 0;
  for (const char* seed : {"1", "2", "3"}) {
    const Csv eval((out / "dqn_mountaincar" / ("seed_" + std::string(seed)) / "eval.csv").string());
    REQUIRE(eval.size() == 20);
    double sum = 0;
    for (std::size_t i = 0; i < eval.size(); ++i) sum += eval.number(i, "return");
    MESSAGE("seed " << std::string(seed) << ": final greedy mean return " << sum / 20);
    solved += sum / 20 >= -110;
  }
  CHECK(solved >= 2);
}
