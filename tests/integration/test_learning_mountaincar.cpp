// Learning MountainCar-v0 with rl-baselines3-zoo's DQN settings (configs/dqn_mountaincar.toml), 3
// fixed seeds: the final model's greedy mean over 20 episodes must reach -120 on at least 2 of
// them; a uniformly random policy never reaches the goal (-200). Measured with mlp 1.5 for seeds
// 1-9: -167.45, -117.85, -118.8, -100.7, -99.95, -116.4, -108.3, -105.5, -110.3 (median -110.3:
// Gymnasium's threshold, -110, is reached by 4 of 9; the zoo's benchmark is -100.8 +- 9.9 for its
// one agent).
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
    solved += sum / 20 >= -120;
  }
  CHECK(solved >= 2);
}
