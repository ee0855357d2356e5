// engine sweep (local backend), engine eval and engine table through the real binary.
#include <doctest/doctest.h>

#include <csignal>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "../support/process.hpp"
#include "io/csv.hpp"

namespace fs = std::filesystem;
using Csv = rle::engine::CsvTable;
using rle::test::read_file;
using rle::test::Result;
using rle::test::run_engine;
using rle::test::TempDir;

namespace {

const std::string kConfigs = RLE_TEST_CONFIG_DIR;

// 2 configs x 3 seeds of short CartPole/Acrobot runs that train every 4 steps.
std::vector<std::string> sweep_args(const fs::path& out) {
  return {"sweep",
          kConfigs + "/dqn_cartpole.toml",
          kConfigs + "/dqn_acrobot.toml",
          "--seeds",
          "3",
          "--jobs",
          "2",
          "--out",
          out.string(),
          "--set",
          "experiment.total_timesteps=4000",
          "--set",
          "agent.learning_starts=100",
          "--set",
          "agent.train_freq=2",
          "--set",
          "experiment.eval_episodes=2",
          "--set",
          "experiment.checkpoint_interval=1000"};
}

std::vector<fs::path> run_dirs(const fs::path& out) {
  std::vector<fs::path> dirs;
  for (const char* name : {"dqn_cartpole", "dqn_acrobot"})
    for (const char* seed : {"1693526400", "1693612800", "1693699200"})
      dirs.push_back(out / name / (std::string("seed_") + seed));
  return dirs;
}

}  // namespace

TEST_CASE("a sweep stopped midway and started again completes every run once, as an uninterrupted sweep") {
  TempDir straight, stopped;
  const Result full = run_engine(sweep_args(straight.path()));
  CAPTURE(full.err);
  REQUIRE(full.code == 0);
  CHECK(full.out.find("RUN") == 0);

  // Stopped once the first run is complete, while others are under way.
  const Result first =
      run_engine(sweep_args(stopped.path()), "", {SIGINT, 0.3, run_dirs(stopped.path())[0] / "summary.json"});
  CAPTURE(first.err);
  CHECK(first.code == 130);
  const Result second = run_engine(sweep_args(stopped.path()));
  CAPTURE(second.err);
  REQUIRE(second.code == 0);
  for (const auto& dir : run_dirs(stopped.path())) {
    CAPTURE(dir);
    const fs::path twin = straight / fs::relative(dir, stopped.path()).string();
    for (const char* f : {"episodes.csv", "updates.csv", "eval.csv", "model_final.pt", "config.toml"})
      CHECK(read_file(dir / f) == read_file(twin / f));
  }
  // A third start has nothing left to do.
  const Result third = run_engine(sweep_args(stopped.path()));
  CHECK(third.code == 0);
  std::size_t skipped = 0;
  for (std::size_t at = third.out.find("skipped (already done)"); at != std::string::npos;
       at = third.out.find("skipped (already done)", at + 1))
    ++skipped;
  CHECK(skipped == 6);

  const std::string manifest = read_file(stopped / "manifest.json");
  for (const char* key :
       {"\"backend\": \"local\"", "\"seeds\": [", "1693699200", "\"plugins\": [", "\"started_at\"", "\"finished_at\"",
        "\"host\"", "dqn_acrobot/seed_1693612800", "\"status\": \"skipped (already done)\"", "\"command\": \"sweep\""})
    CHECK(manifest.find(key) != std::string::npos);
  // The first start's time stays the sweep's start; each of the three starts keeps its own times.
  const auto json = nlohmann::json::parse(manifest);
  REQUIRE(json.at("starts").size() == 3);
  CHECK(json.at("started_at") == json.at("starts")[0].at("started_at"));
  CHECK(json.at("finished_at") == json.at("starts")[2].at("finished_at"));
  for (const auto& start : json.at("starts")) CHECK(start.at("started_at") <= start.at("finished_at"));
}

TEST_CASE("a sweep's runs start the engine binary the sweep started with, though a rebuild replaces it meanwhile") {
  TempDir prefix, out;
  fs::create_directories(prefix / "bin");
  fs::create_directories(prefix / "lib" / "rle");
  const fs::path engine = prefix / "bin" / "engine";
  fs::copy_file(RLE_TEST_ENGINE, engine);
  fs::create_directory_symlink(RLE_TEST_PLUGIN_DIR, prefix / "lib" / "rle" / "plugins");
  // Once the first run has finished, a "rebuild" writes a new file in the engine's place, one that fails.
  const auto first = out / "dqn_cartpole" / "seed_1" / "summary.json";
  const std::string rebuild = "(while [ ! -e " + rle::test::shell_quote(first.string()) +
                              " ]; do sleep 0.02; done; rm " + rle::test::shell_quote(engine.string()) +
                              "; printf '#!/bin/sh\\nexit 3\\n' > " + rle::test::shell_quote(engine.string()) +
                              "; chmod +x " + rle::test::shell_quote(engine.string()) + ") & ";
  const Result r =
      run_engine({"sweep", kConfigs + "/dqn_cartpole.toml", "--seeds", "1,2,3", "--out", out.path().string(), "--set",
                  "experiment.total_timesteps=300", "--set", "experiment.eval_episodes=1"},
                 rebuild, {}, engine.string());
  CAPTURE(r.err);
  CHECK(r.code == 0);
  REQUIRE(read_file(engine).rfind("#!/bin/sh", 0) == 0);  // it was replaced
  for (const char* seed : {"seed_1", "seed_2", "seed_3"})
    CHECK(fs::exists(out / "dqn_cartpole" / seed / "summary.json"));
}

TEST_CASE("a plugin that crashes fails its run, not the sweep") {
  TempDir out;
  const auto crash = out.write("crash.toml",
                               "[experiment]\nname = \"crash\"\ntotal_timesteps = 300\n"
                               "[env]\nplugin = \"hostile_env\"\nmode = \"abort\"\nat_step = 120\n");
  const Result r = run_engine({"sweep", crash.string(), kConfigs + "/dqn_cartpole.toml", "--jobs", "2", "--out",
                               (out / "runs").string(), "--plugin-path", RLE_TEST_HOSTILE_PLUGIN_DIR, "--set",
                               "experiment.total_timesteps=300", "--set", "experiment.eval_episodes=1"});
  CAPTURE(r.out);
  CHECK(r.code == 1);
  CHECK(r.out.find("failed (signal 6)") != std::string::npos);
  CHECK(r.out.find("done") != std::string::npos);
  CHECK(fs::exists(out / "runs" / "dqn_cartpole" / "seed_1693526400" / "summary.json"));
  CHECK_FALSE(fs::exists(out / "runs" / "crash" / "seed_0" / "summary.json"));
}

TEST_CASE("grids multiply runs and name them; bad sweep input is refused before anything runs") {
  TempDir out;
  const Result r = run_engine({"sweep", kConfigs + "/dqn_cartpole.toml", "--grid", "agent.batch_size=16,32", "--grid",
                               "agent.gamma=0.9,0.99", "--seeds", "1693526400,7", "--out", out.path().string(), "--set",
                               "experiment.total_timesteps=300", "--set", "experiment.eval_episodes=1", "--jobs", "2"});
  CAPTURE(r.err);
  REQUIRE(r.code == 0);
  for (const char* name :
       {"dqn_cartpole__agent.batch_size=16__agent.gamma=0.9", "dqn_cartpole__agent.batch_size=32__agent.gamma=0.99"})
    for (const char* seed : {"seed_1693526400", "seed_7"}) {
      CAPTURE(name);
      REQUIRE(fs::exists(out / name / seed / "config.toml"));
    }
  CHECK(read_file(out / "dqn_cartpole__agent.batch_size=16__agent.gamma=0.9" / "seed_7" / "config.toml")
            .find("batch_size = 16\n") != std::string::npos);
  for (const auto& [args, needle] : std::vector<std::pair<std::vector<std::string>, std::string>>{
           {{"sweep", kConfigs + "/dqn_cartpole.toml", "--seeds", "0"}, "a count must be 1..20"},
           {{"sweep", kConfigs + "/dqn_cartpole.toml", "--seeds", "x,y"}, "expected paper, a count N, or a list"},
           {{"sweep", kConfigs + "/dqn_cartpole.toml", "--grid", "agent.gamma"}, "expected table.key=value1,value2"},
           {{"sweep", kConfigs + "/dqn_cartpole.toml", "--grid", "agent.gamma=2.0"},
            "agent.gamma = 2.0 is out of range"},
           {{"sweep", kConfigs + "/dqn_cartpole.toml", "--backend", "k8s"}, "--backend k8s: expected local or slurm"},
           {{"sweep"}, "expected at least one CONFIG"}}) {
    TempDir empty;
    auto full = args;
    full.insert(full.end(), {"--out", (empty / "runs").string()});
    const Result bad = run_engine(full);
    CAPTURE(bad.err);
    CHECK(bad.code == 2);
    CHECK(bad.err.find(needle) != std::string::npos);
    CHECK_FALSE(fs::exists(empty / "runs"));
  }
}

TEST_CASE("engine eval is deterministic for a seed and writes returns and a Q-value trace; table reproduces them") {
  TempDir out;
  REQUIRE(run_engine({"sweep", kConfigs + "/dqn_cartpole.toml", "--seeds", "2", "--out", out.path().string(), "--set",
                      "experiment.total_timesteps=2000", "--set", "agent.learning_starts=100", "--set",
                      "agent.train_freq=4"})
              .code == 0);
  const fs::path run = out / "dqn_cartpole" / "seed_1693526400";
  const Result a = run_engine({"eval", run.string(), "--episodes", "5", "--seed", "3"});
  CAPTURE(a.err);
  REQUIRE(a.code == 0);
  const std::string returns = read_file(run / "eval_best.csv"), trace = read_file(run / "eval_best_trace.csv");
  REQUIRE(run_engine({"eval", run.string(), "--episodes", "5", "--seed", "3"}).code == 0);
  CHECK(read_file(run / "eval_best.csv") == returns);
  CHECK(read_file(run / "eval_best_trace.csv") == trace);
  REQUIRE(run_engine({"eval", run.string(), "--episodes", "5", "--seed", "4"}).code == 0);
  CHECK(read_file(run / "eval_best_trace.csv") != trace);

  const Csv episodes((run / "eval_best.csv").string()), steps((run / "eval_best_trace.csv").string());
  REQUIRE(episodes.size() == 5);
  double total_length = 0;
  for (std::size_t i = 0; i < episodes.size(); ++i) total_length += episodes.number(i, "length");
  CHECK(steps.size() == static_cast<std::size_t>(total_length));
  CHECK(steps.has("max_q"));
  CHECK(steps.has("reward"));

  // Table 2 over the 2 runs x 20 episodes of their best models.
  const Result table = run_engine({"table", out.path().string()});
  CAPTURE(table.err);
  REQUIRE(table.code == 0);
  double sum = 0, best = -1e300;
  for (const char* seed : {"seed_1693526400", "seed_1693612800"}) {
    const Csv e((out / "dqn_cartpole" / seed / "eval_best.csv").string());
    REQUIRE(e.size() == 20);
    for (std::size_t i = 0; i < e.size(); ++i)
      sum += e.number(i, "return"), best = std::max(best, e.number(i, "return"));
  }
  char row[128], tail[128];
  std::snprintf(row, sizeof row, "%-16s %-10s %5d %10.2f ", "CartPole-v1", "DQN", 2, sum / 40);
  std::snprintf(tail, sizeof tail, " %10.2f   %12s %12s", best, "77.54", "281.00");  // labelled DQN and TQN
  const auto at = table.out.find(row);
  REQUIRE(at != std::string::npos);
  const std::string line = table.out.substr(at, table.out.find('\n', at) - at);
  CHECK(line.find(tail) != std::string::npos);
  // R_mean's CI over the two runs: between their means, around R_mean.
  double lower = 0, upper = 0;
  REQUIRE(std::sscanf(line.c_str() + line.find('['), "[%lf, %lf]", &lower, &upper) == 2);
  CHECK(lower <= sum / 40 + 0.005);
  CHECK(sum / 40 - 0.005 <= upper);
  CHECK(lower < upper);

  // --model final plays model_final.pt: the episodes the run's own final evaluation played.
  const Result final_table = run_engine({"table", out.path().string(), "--model", "final"});
  CAPTURE(final_table.err);
  REQUIRE(final_table.code == 0);
  CHECK(final_table.out.find("each run's final model") != std::string::npos);
  const Csv played((out / "dqn_cartpole" / "seed_1693526400" / "eval_final.csv").string());
  const Csv at_the_end((out / "dqn_cartpole" / "seed_1693526400" / "eval.csv").string());
  REQUIRE(played.size() == at_the_end.size());
  for (std::size_t i = 0; i < played.size(); ++i) CHECK(played.at(i, "return") == at_the_end.at(i, "return"));
  const Result missing = run_engine({"eval", (out / "nowhere").string()});
  CHECK(missing.code == 2);
  CHECK(missing.err.find("not a run directory") != std::string::npos);
}
