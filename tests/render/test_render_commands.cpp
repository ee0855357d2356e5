// The commands that draw: engine render (a reset state as PNG) and engine eval --frames/--video
// (the greedy episodes as PNG files and one GIF), through the real engine binary.
#include <doctest/doctest.h>

#include <filesystem>
#include <string>

#include "../support/process.hpp"
#include "images.hpp"
#include "io/csv.hpp"

namespace fs = std::filesystem;
using Csv = rle::engine::CsvTable;
using rle::test::read_file;
using rle::test::read_gif;
using rle::test::read_png;
using rle::test::run_engine;
using rle::test::TempDir;

namespace {

const std::string kConfigs = RLE_TEST_CONFIG_DIR;

// A short run of a paper config: its run directory under `out`.
fs::path short_run(const std::string& config, const TempDir& out) {
  const auto r = run_engine({"run", kConfigs + "/" + config + ".toml", "--out", out.path().string(), "--set",
                             "experiment.total_timesteps=1500", "--set", "experiment.eval_episodes=1"});
  CAPTURE(r.err);
  REQUIRE(r.code == 0);
  return out / config / "seed_1693526400";
}

void check_one_line_error(const rle::test::Result& r, const std::string& needle) {
  CAPTURE(r.err);
  CHECK(r.code == 2);
  REQUIRE(r.err_lines().size() == 1);
  CHECK(r.err_lines()[0].find(needle) != std::string::npos);
}

}  // namespace

TEST_CASE("engine render draws the reset state of a config or a run, the same for the same seed") {
  TempDir out;
  const fs::path a = out / "a.png", b = out / "b.png", c = out / "c.png", run_png = out / "run.png";
  REQUIRE(run_engine({"render", kConfigs + "/tqn_cartpole.toml", "--seed", "3", "--out", a.string()}).code == 0);
  REQUIRE(run_engine({"render", kConfigs + "/dqn_cartpole.toml", "--seed", "3", "--out", b.string()}).code == 0);
  REQUIRE(run_engine({"render", kConfigs + "/dqn_cartpole.toml", "--seed", "4", "--out", c.string()}).code == 0);
  const auto frame = read_png(a);
  CHECK(frame.width == 600);
  CHECK(frame.height == 400);
  CHECK(read_file(a) == read_file(b));  // the environment and the seed decide, not the network
  CHECK(read_file(a) != read_file(c));

  TempDir runs;
  const fs::path run = short_run("dqn_acrobot", runs);
  REQUIRE(run_engine({"render", run.string(), "--out", run_png.string()}).code == 0);
  const auto acrobot = read_png(run_png);
  CHECK(acrobot.width == 500);
  CHECK(acrobot.height == 500);
  TempDir other;
  const fs::path from_config = other / "config.png";
  REQUIRE(run_engine({"render", kConfigs + "/dqn_acrobot.toml", "--out", from_config.string()}).code == 0);
  CHECK(read_file(from_config) == read_file(run_png));  // both reset with the config's seed

  // The hostile plugin's environment, well behaved (mode none), has no frame.
  check_one_line_error(
      run_engine({"render", kConfigs + "/dqn_cartpole.toml", "--plugin-path", RLE_TEST_HOSTILE_PLUGIN_DIR, "--set",
                  "env.plugin=hostile_env", "--out", (out / "h.png").string()}),
      "environment plugin 'hostile_env' (Hostile-v0) does not render");
  CHECK_FALSE(fs::exists(out / "h.png"));
  check_one_line_error(run_engine({"render", kConfigs + "/dqn_cartpole.toml"}), "--out");
}

TEST_CASE("engine eval --frames and --video: every K-th frame of each greedy episode, the same episodes") {
  TempDir runs;
  const fs::path run = short_run("tqn_lunarlander", runs);
  REQUIRE(run_engine({"eval", run.string(), "--episodes", "2"}).code == 0);
  const std::string plain = read_file(run / "eval_best_trace.csv");

  const fs::path frames = run / "frames", video = run / "episodes.gif";
  const auto r = run_engine({"eval", run.string(), "--episodes", "2", "--frames", frames.string(), "--every", "10",
                             "--video", video.string(), "--fps", "25"});
  CAPTURE(r.err);
  REQUIRE(r.code == 0);
  CHECK(read_file(run / "eval_best_trace.csv") == plain);  // drawing (and its particles) changes nothing

  const Csv eval((run / "eval_best.csv").string());
  REQUIRE(eval.size() == 2);
  std::size_t expected = 0;
  for (std::size_t e = 0; e < 2; ++e) {
    const auto length = static_cast<std::int64_t>(eval.number(e, "length"));
    expected += length / 10 + 1;  // steps 0, 10, ..., up to the episode's length
    char name[64];
    std::snprintf(name, sizeof name, "episode_%03zu_step_%04lld.png", e, static_cast<long long>(length / 10 * 10));
    CHECK(fs::exists(frames / name));
  }
  std::size_t pngs = 0;
  for (const auto& f : fs::directory_iterator(frames)) pngs += f.path().extension() == ".png";
  CHECK(pngs == expected);
  const auto first = read_png(frames / "episode_000_step_0000.png");
  CHECK(first.width == 600);
  CHECK(first.height == 400);
  const auto gif = read_gif(video);
  CHECK(gif.width == 600);
  CHECK(gif.height == 400);
  CHECK(gif.frames.size() == expected);
  CHECK(gif.delays[1] == 4);  // 25 frames per second: 4/100 s each
  CHECK(r.out.find(std::to_string(expected) + " frames -> " + frames.string()) != std::string::npos);
}

TEST_CASE("engine eval --frames on an environment that does not render: one line naming it, nothing written") {
  TempDir runs;
  const std::string hostile = RLE_TEST_HOSTILE_PLUGIN_DIR;  // its environment (mode none) has no frame
  const auto r = run_engine({"run", kConfigs + "/dqn_cartpole.toml", "--out", runs.path().string(), "--plugin-path",
                             hostile, "--set", "env.plugin=hostile_env", "--set", "experiment.total_timesteps=1200",
                             "--set", "agent.learning_starts=1000", "--set", "experiment.eval_episodes=1"});
  REQUIRE(r.code == 0);
  const fs::path run = runs / "dqn_cartpole" / "seed_1693526400", frames = run / "frames";
  check_one_line_error(
      run_engine({"eval", run.string(), "--episodes", "1", "--frames", frames.string(), "--plugin-path", hostile}),
      "environment plugin 'hostile_env' (Hostile-v0) does not render");
  CHECK_FALSE(fs::exists(frames));
  CHECK_FALSE(fs::exists(run / "eval_best.csv"));
  check_one_line_error(run_engine({"eval", run.string(), "--video", (run / "v.gif").string(), "--fps", "60"}), "--fps");
}
