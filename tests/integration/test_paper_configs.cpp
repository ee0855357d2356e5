// A short training run of every paper config and every ablation through the real engine: it
// starts, trains (finite losses), and writes its records.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "../support/process.hpp"
#include "io/csv.hpp"

using Csv = rle::engine::CsvTable;
using rle::test::read_file;
using rle::test::run_engine;
using rle::test::TempDir;

namespace {

namespace fs = std::filesystem;

// Trains `config` (relative to configs/, without .toml) for 2,000 steps into `out` and checks that
// it wrote its records with finite losses; returns its run directory.
fs::path train_briefly(const std::string& config, const TempDir& out) {
  CAPTURE(config);
  const auto r =
      run_engine({"run", std::string(RLE_TEST_CONFIG_DIR) + "/" + config + ".toml", "--out", out.path().string(),
                  "--set", "experiment.total_timesteps=2000", "--set", "experiment.eval_episodes=2"});
  CAPTURE(r.err);
  REQUIRE(r.code == 0);
  const auto dir = out / fs::path(config).filename() / "seed_1693526400";
  const Csv episodes((dir / "episodes.csv").string()), updates((dir / "updates.csv").string());
  CHECK(episodes.size() >= 1);
  REQUIRE(updates.size() >= 4);
  for (std::size_t i = 0; i < updates.size(); ++i) {
    CHECK(std::isfinite(updates.number(i, "loss")));
    CHECK(std::isfinite(updates.number(i, "q_mean")));
  }
  CHECK(Csv((dir / "eval.csv").string()).size() == 2);
  return dir;
}

void smoke(const std::string& name, const std::string& parameters) {
  TempDir out;
  const fs::path dir = train_briefly(name, out);
  const auto summary = read_file(dir / "summary.json");
  CHECK(summary.find("\"parameter_count\": " + parameters) != std::string::npos);
  const auto config = read_file(dir / "config.toml");
  CHECK(config.find("max_episode_steps = 500\n") != std::string::npos);
  CHECK(config.find("seed = 1693526400\n") != std::string::npos);
}

}  // namespace

// Parameter counts: MLP obs-256-256-n and the TQN, for observation sizes 4, 6 and 8.
TEST_CASE("dqn_cartpole") { smoke("dqn_cartpole", "67586"); }
TEST_CASE("dqn_acrobot") { smoke("dqn_acrobot", "68355"); }
TEST_CASE("dqn_lunarlander") { smoke("dqn_lunarlander", "69124"); }
TEST_CASE("tqn_cartpole") { smoke("tqn_cartpole", "43970"); }
TEST_CASE("tqn_acrobot") { smoke("tqn_acrobot", "49155"); }
TEST_CASE("tqn_lunarlander") { smoke("tqn_lunarlander", "54532"); }

TEST_CASE("every config in configs/ablations trains with finite losses") {
  std::vector<std::string> ablations;
  for (const auto& e : fs::directory_iterator(std::string(RLE_TEST_CONFIG_DIR) + "/ablations"))
    if (e.path().extension() == ".toml") ablations.push_back("ablations/" + e.path().stem().string());
  std::sort(ablations.begin(), ablations.end());
  CHECK(ablations.size() >= 29);
  for (const auto& config : ablations) {
    TempDir out;
    train_briefly(config, out);
  }
}
