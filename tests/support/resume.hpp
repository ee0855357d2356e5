// Interrupting runs and resuming them: the same run straight and interrupted must end byte for
// byte the same (integration_reliability, integration_resume).
#pragma once

#include <doctest/doctest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "io/tensorboard.hpp"
#include "process.hpp"

namespace rle::test {

namespace fs = std::filesystem;

inline const std::string kConfigs = RLE_TEST_CONFIG_DIR;

// A run long enough to interrupt (`config` relative to configs/): training every 4 steps from step 100.
inline std::vector<std::string> run_args(const std::string& config, const fs::path& out, std::int64_t steps,
                                         const std::vector<std::string>& extra = {}) {
  std::vector<std::string> args = {"run",   kConfigs + "/" + config + ".toml",
                                   "--out", out.string(),
                                   "--set", "experiment.total_timesteps=" + std::to_string(steps),
                                   "--set", "agent.learning_starts=100",
                                   "--set", "agent.train_freq=4",
                                   "--set", "experiment.eval_episodes=3",
                                   "--set", "experiment.checkpoint_interval=500"};
  args.insert(args.end(), extra.begin(), extra.end());
  return args;
}

// The summary without its "timing" object, the one part that depends on the machine and the clock.
inline std::string summary_without_timing(const fs::path& file) {
  const std::string s = read_file(file);
  return s.substr(0, s.find("\"timing\""));
}

inline void check_identical(const fs::path& a, const fs::path& b) {
  for (const char* f : {"config.toml", "episodes.csv", "updates.csv", "eval.csv", "model_best.pt", "model_final.pt"}) {
    CAPTURE(f);
    CHECK(read_file(a / f) == read_file(b / f));
  }
  CHECK(fs::exists(a / "evals.csv") == fs::exists(b / "evals.csv"));
  if (fs::exists(a / "evals.csv")) CHECK(read_file(a / "evals.csv") == read_file(b / "evals.csv"));
  CHECK(summary_without_timing(a / "summary.json") == summary_without_timing(b / "summary.json"));
  CHECK_FALSE(fs::exists(b / "checkpoint.rle"));  // spent once the run completes
  // One TensorBoard file, cut back to each checkpoint and continued: the same scalars (wall times
  // aside) as the uninterrupted run's, none twice.
  auto scalars = [](const fs::path& run) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(run / "tensorboard")) files.push_back(e.path());
    REQUIRE(files.size() == 1);
    return rle::engine::read_scalars(files[0]);
  };
  const auto expected = scalars(a), got = scalars(b);
  REQUIRE(got.size() == expected.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    CAPTURE(i);
    CHECK(got[i].tag == expected[i].tag);
    CHECK(got[i].step == expected[i].step);
    CHECK(got[i].value == expected[i].value);
  }
}

// Interrupts a run twice and resumes it: `first` seconds after its first periodic checkpoint, then
// `second` seconds after the resumed run's first checkpoint.
inline void interrupted_twice(const std::string& config, std::int64_t steps, double first, double second, int signal,
                              int expected_code, const std::vector<std::string>& extra = {}) {
  CAPTURE(config);
  CAPTURE(signal);
  TempDir straight, interrupted;
  REQUIRE(run_engine(run_args(config, straight.path(), steps, extra)).code == 0);
  const fs::path run = fs::path(config).filename() / "seed_1693526400", a = straight / run, b = interrupted / run;

  const Result r1 =
      run_engine(run_args(config, interrupted.path(), steps, extra), "", {signal, first, b / "checkpoint.rle"});
  CAPTURE(r1.err);
  REQUIRE(r1.code == expected_code);
  REQUIRE(fs::exists(b / "checkpoint.rle"));
  const Result r2 = run_engine({"run", "--resume", b.string()}, "", {signal, second, b / "checkpoint.rle"});
  CAPTURE(r2.err);
  REQUIRE((r2.code == expected_code || r2.code == 0));
  // A signal that lands after the run's last write (a loaded machine) leaves it complete: resuming
  // it then is refused as already complete, and there is nothing left to resume.
  if (r2.code != 0 && !fs::exists(b / "summary.json")) REQUIRE(run_engine({"run", "--resume", b.string()}).code == 0);
  check_identical(a, b);
}

}  // namespace rle::test
