// engine study through the real binary: a tiny study end to end, again (every run skipped, the same
// statistics), stopped and started again (the same statistics as uninterrupted), the estimate alone,
// and bad study files refused in one line before anything is written.
#include <doctest/doctest.h>

#include <csignal>
#include <filesystem>
#include <regex>

#include "../support/process.hpp"
#include "io/run_files.hpp"

namespace fs = std::filesystem;
using rle::test::read_file;
using rle::test::Result;
using rle::test::run_engine;
using rle::test::TempDir;

namespace {

const std::string kConfigs = RLE_TEST_CONFIG_DIR;

// Two experiments on two environments, two seeds, short runs with evaluations during training.
std::string tiny_study() {
  return "[study]\nenvironments = [\"acrobot\", \"cartpole\"]\nseeds = [1, 2]\neval_freq = 500\neval_episodes = 2\n"
         "table_episodes = 3\nreps = 2000\ncompare = [[\"TQN\", \"DQN\"]]\nbatch_dependence = [\"TQN\", \"DQN\"]\n"
         "batch_dependence_minibatches = 2\n[study.total_timesteps]\nacrobot = 1200\ncartpole = 1200\n"
         "[[experiment]]\nlabel = \"DQN\"\nconfig = \"" +
         kConfigs + "/dqn_{env}.toml\"\nset = [\"experiment.eval_episodes=3\"]\n[[experiment]]\nlabel = \"TQN\"\n" +
         "config = \"" + kConfigs + "/tqn_{env}.toml\"\nset = [\"experiment.eval_episodes=3\"]\n";
}

std::size_t count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

}  // namespace

TEST_CASE("a study runs, reports, tabulates, measures and summarises into one directory; again, it skips every run") {
  TempDir dir;
  const auto file = dir.write("tiny.toml", tiny_study());
  const fs::path out = dir / "out";
  const Result first = run_engine({"study", file.string(), "--jobs", "2", "--out", out.string()});
  CAPTURE(first.err);
  REQUIRE(first.code == 0);
  CHECK(first.err.find("study tiny: 8 runs (2 experiments x 2 environments, 2 seeds)") != std::string::npos);
  CHECK(count(read_file(out / "estimate.txt"), "\n") == 6);  // the header, 4 experiments x environments, the total
  for (const char* f : {"manifest.json", "report.txt", "report/report.json", "table2_best.txt", "table2_final.txt",
                        "batch_dependence.csv", "summary.md"})
    CHECK(fs::is_regular_file(out / f));
  for (const char* run : {"dqn_acrobot/seed_1", "dqn_cartpole/seed_2", "tqn_acrobot/seed_2", "tqn_cartpole/seed_1"}) {
    const auto summary = rle::engine::read_summary(out / "runs" / run / "summary.json");
    CHECK(summary.total_timesteps == 1200);
    REQUIRE(summary.evaluations);
    CHECK(summary.evaluations->count == 2);  // every 500 steps
    CHECK(summary.eval.episodes == 3);
  }
  CHECK(read_file(out / "manifest.json").find("\"command\": \"study ") != std::string::npos);
  CHECK(read_file(out / "manifest.json").find("\"threads_per_run\": 1,") != std::string::npos);  // whatever the cores

  // The statistics of both protocols with the one pair asked for, and Table 2 of both models.
  const std::string summary = read_file(out / "summary.md");
  CHECK(count(summary, "| Acrobot-v1 | TQN | DQN |") == 2);  // standard and paper protocols
  CHECK(count(summary, "| all | TQN | DQN |") == 1);
  CHECK(summary.find("| DQN | TQN |") == std::string::npos);  // the reverse was not asked for
  CHECK(summary.find("| all | DQN | 2 |") != std::string::npos);
  CHECK(read_file(out / "table2_best.txt").find("Table 2: greedy play of each run's best model, 3 episodes") == 0);
  // The MLP's Q-values do not depend on their batch at all; the batch-attention TQN's do.
  const auto dependence = rle::engine::CsvTable(out / "batch_dependence.csv");
  REQUIRE(dependence.size() == 8);
  for (std::size_t r = 0; r < dependence.size(); ++r) {
    CHECK(dependence.integer(r, "states") == 2 * (dependence.at(r, "env") == "CartPole-v1" ? 64 : 128));
    if (dependence.at(r, "experiment") == "DQN") CHECK(dependence.number(r, "mean_abs_difference") == 0);
    else CHECK(dependence.number(r, "mean_abs_difference") > 0);
  }
  CHECK(summary.find("## Batch dependence of the final models") != std::string::npos);
  CHECK(fs::is_regular_file(out / "figures" / "aggregates_standard.png"));
  CHECK(summary.find("(figures/aggregates_standard.png)") != std::string::npos);

  // Again: nothing to run, the same statistics.
  const std::string report = read_file(out / "report" / "report.json");
  const Result again = run_engine({"study", file.string(), "--jobs", "2", "--out", out.string()});
  CAPTURE(again.err);
  REQUIRE(again.code == 0);
  CHECK(count(again.out, "skipped (already done)") == 8);
  CHECK(read_file(out / "report" / "report.json") == report);
  CHECK(read_file(out / "summary.md") == summary);
}

TEST_CASE("a study stopped midway and started again gives the statistics of an uninterrupted one") {
  TempDir dir;
  const auto file = dir.write("tiny.toml", tiny_study());
  const Result straight = run_engine({"study", file.string(), "--jobs", "2", "--out", (dir / "straight").string()});
  REQUIRE(straight.code == 0);
  const fs::path out = dir / "stopped";
  const Result stopped = run_engine({"study", file.string(), "--jobs", "2", "--out", out.string()}, "",
                                    {SIGINT, 0.2, out / "runs" / "dqn_acrobot" / "seed_1" / "summary.json"});
  CAPTURE(stopped.err);
  CHECK(stopped.code == 130);
  CHECK_FALSE(fs::exists(out / "summary.md"));
  const Result resumed = run_engine({"study", file.string(), "--jobs", "2", "--out", out.string()});
  CAPTURE(resumed.err);
  REQUIRE(resumed.code == 0);
  CHECK(count(resumed.out, "skipped (already done)") >= 1);
  CHECK(read_file(out / "report" / "report.json") == read_file(dir / "straight" / "report" / "report.json"));
  CHECK(read_file(out / "batch_dependence.csv") == read_file(dir / "straight" / "batch_dependence.csv"));
}

TEST_CASE("engine study --estimate-only times each experiment and runs nothing else; --seeds overrides the file's") {
  TempDir dir;
  const auto file = dir.write("tiny.toml", tiny_study());
  const Result r =
      run_engine({"study", file.string(), "--estimate-only", "--seeds", "3", "--out", (dir / "out").string()});
  CAPTURE(r.err);
  REQUIRE(r.code == 0);
  CHECK(r.err.find("study tiny: 12 runs (2 experiments x 2 environments, 3 seeds)") != std::string::npos);
  const std::string estimate = read_file(dir / "out" / "estimate.txt");
  CHECK(std::regex_search(estimate, std::regex(R"(TQN +acrobot +[0-9]+ +[0-9.]+ +3\n)")));
  CHECK(estimate.find("12 runs left: about") != std::string::npos);
  CHECK_FALSE(fs::exists(dir / "out" / "runs"));
  CHECK_FALSE(fs::exists(dir / "out" / "estimate"));  // the timed runs' scratch is gone
}

TEST_CASE("a bad study file is one line naming the file, line and key, exit 2, and nothing is written") {
  TempDir dir;
  const std::string good = tiny_study();
  struct Case {
    std::string from, to, message;
  };
  const std::vector<Case> cases{
      {"eval_freq = 500", "eval_frq = 500", "bad.toml:4:12: unknown key study.eval_frq (did you mean 'eval_freq'?)"},
      {"eval_freq = 500", "eval_freq = -5", "bad.toml:4:13: study.eval_freq must be an integer >= 0"},
      {"[[\"TQN\", \"DQN\"]]", "[[\"TQN\", \"DQM\"]]", "study.compare: no experiment 'DQM' (did you mean 'DQN'?)"},
      {"acrobot = 1200", "acrobat = 1200", "no environment 'acrobat' in study.environments (did you mean 'acrobot'?)"},
      {"/dqn_{env}.toml", "/nope_{env}.toml", "experiment 'DQN' on acrobot: "},
      {"experiment.eval_episodes=3\"]\n[[experiment]]", "agent.gama=0.9\"]\n[[experiment]]",
       "unknown key agent.gama (did you mean 'gamma'?)"},
      {"seeds = [1, 2]", "seeds = 40", "study.seeds = 40: a count must be 1..20 (the paper's seeds)"},
      {"/dqn_{env}.toml", "/dqn.toml", "its config must contain {env}"},
      {"[study]", "[stduy]", "unknown key stduy (did you mean 'study'?)"},
      {"reps = 2000", "reps = 2000 x", "bad.toml:7:"},  // not TOML
  };
  for (const auto& c : cases) {
    CAPTURE(c.to);
    std::string text = good;
    REQUIRE(text.find(c.from) != std::string::npos);
    text.replace(text.find(c.from), c.from.size(), c.to);
    const auto file = dir.write("bad.toml", text);
    const Result r = run_engine({"study", file.string(), "--out", (dir / "out").string()});
    CHECK(r.code == 2);
    CHECK(r.err.find(c.message) != std::string::npos);
    CHECK(count(r.err, "\n") == 1);
    CHECK_FALSE(fs::exists(dir / "out"));
  }
  CHECK(run_engine({"study", (dir / "missing.toml").string()}).err.find("missing.toml: no such study file") !=
        std::string::npos);
}
