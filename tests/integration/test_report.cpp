// engine report on the paper's own CartPole logs and on a small sweep of ours.
#include <doctest/doctest.h>

#include <filesystem>

#include "../support/process.hpp"
#include "io/csv.hpp"

namespace fs = std::filesystem;
using Csv = rle::engine::CsvTable;
using rle::test::read_file;
using rle::test::Result;
using rle::test::run_engine;
using rle::test::TempDir;

namespace {

// A row of aggregates.csv; `env` "" matches any environment (the paper's CartPole logs have one).
double point(const Csv& csv, const std::string& protocol, const std::string& algorithm, const std::string& metric,
             const char* column = "point", const std::string& env = "") {
  for (std::size_t i = 0; i < csv.size(); ++i)
    if (csv.at(i, "protocol") == protocol && csv.at(i, "algorithm") == algorithm && csv.at(i, "metric") == metric &&
        (env.empty() || csv.at(i, "env") == env))
      return csv.number(i, column);
  FAIL("no " << protocol << " " << env << " " << algorithm << " " << metric);
  return 0;
}

// `engine sweep ARGS...` of 2 seeds into `sweep`, `steps` steps each and one evaluation episode.
void brief_sweep(std::vector<std::string> args, const std::string& sweep, int steps) {
  args.insert(args.begin(), "sweep");
  args.insert(args.end(),
              {"--seeds", "2", "--jobs", "2", "--out", sweep, "--set",
               "experiment.total_timesteps=" + std::to_string(steps), "--set", "experiment.eval_episodes=1"});
  const Result r = run_engine(args);
  CAPTURE(r.err);
  REQUIRE(r.code == 0);
}

// Whether aggregates.csv has a row of the experiment in that protocol and scope.
bool has(const Csv& csv, const std::string& protocol, const std::string& env, const std::string& algorithm) {
  for (std::size_t i = 0; i < csv.size(); ++i)
    if (csv.at(i, "protocol") == protocol && csv.at(i, "env") == env && csv.at(i, "algorithm") == algorithm)
      return true;
  return false;
}

}  // namespace

TEST_CASE("the paper protocol on the paper's CartPole logs reproduces its statistics figure to 1e-9") {
  TempDir out;
  const Result r =
      run_engine({"report", std::string(RLE_TEST_PAPER_DIR), "--reps", "300", "--out", out.path().string()});
  CAPTURE(r.err);
  REQUIRE(r.code == 0);
  CHECK(r.out.find("min 8 tau 500 max_len 3386 seeds 20") != std::string::npos);
  CHECK(r.out.find("min 8 tau 500 max_len 4959 seeds 20") != std::string::npos);
  const Csv aggregates((out / "aggregates.csv").string());
  CHECK(std::abs(point(aggregates, "paper", "DQN", "median") - 0.0211260481) < 1e-9);
  CHECK(std::abs(point(aggregates, "paper", "DQN", "iqm") - 0.0127821556) < 1e-9);
  CHECK(std::abs(point(aggregates, "paper", "TQN", "median") - 0.0053963687) < 1e-9);
  CHECK(std::abs(point(aggregates, "paper", "TQN", "iqm") - 0.0039414288) < 1e-9);
  for (const char* algorithm : {"DQN", "TQN"})
    for (const char* metric : {"median", "iqm", "mean", "optimality_gap"}) {
      CHECK(point(aggregates, "paper", algorithm, metric, "lower") <= point(aggregates, "paper", algorithm, metric));
      CHECK(point(aggregates, "paper", algorithm, metric) <= point(aggregates, "paper", algorithm, metric, "upper"));
    }
  const Csv poi((out / "probability_of_improvement.csv").string());
  REQUIRE(poi.size() == 2);
  CHECK(std::abs(poi.number(0, "point") - 0.7179507996284239) < 1e-12);
  CHECK(Csv((out / "sample_efficiency.csv").string()).size() == 22);  // 11 points x 2 networks
  CHECK(Csv((out / "training_curves.csv").string()).size() == 3386 + 4959);

  // The same bootstrap seed gives the same CIs; another seed other CIs, the same points.
  TempDir again, other;
  REQUIRE(
      run_engine({"report", std::string(RLE_TEST_PAPER_DIR), "--reps", "300", "--out", again.path().string()}).code ==
      0);
  REQUIRE(run_engine({"report", std::string(RLE_TEST_PAPER_DIR), "--reps", "300", "--seed", "5", "--out",
                      other.path().string()})
              .code == 0);
  CHECK(read_file(again / "aggregates.csv") == read_file(out / "aggregates.csv"));
  const Csv shifted((other / "aggregates.csv").string());
  CHECK(point(shifted, "paper", "DQN", "iqm") == point(aggregates, "paper", "DQN", "iqm"));
  CHECK(point(shifted, "paper", "DQN", "iqm", "lower") != point(aggregates, "paper", "DQN", "iqm", "lower"));
}

TEST_CASE("the standard protocol on a sweep: one score per run, both protocols reported") {
  TempDir out;
  REQUIRE(run_engine({"sweep", std::string(RLE_TEST_CONFIG_DIR) + "/dqn_cartpole.toml",
                      std::string(RLE_TEST_CONFIG_DIR) + "/dqn_acrobot.toml", "--seeds", "3", "--jobs", "2", "--out",
                      (out / "sweep").string(), "--set", "experiment.total_timesteps=1500", "--set",
                      "experiment.eval_episodes=2"})
              .code == 0);
  const Result r =
      run_engine({"report", (out / "sweep").string(), "--reps", "500", "--out", (out / "report").string()});
  CAPTURE(r.err);
  REQUIRE(r.code == 0);
  CHECK(r.out.find("Protocol: paper") != std::string::npos);
  CHECK(r.out.find("Protocol: standard") != std::string::npos);
  const Csv aggregates((out / "report" / "aggregates.csv").string());
  const double iqm = point(aggregates, "standard", "DQN", "iqm", "point", "all");
  CHECK(iqm >= 0);
  CHECK(iqm <= 1.0 + 1e-12);  // normalised with the shared per-environment minimum
  CHECK(r.out.find("runs 3; Acrobot-v1 min") != std::string::npos);
  CHECK(fs::file_size(out / "report" / "report.json") > 100);

  const Result bad = run_engine({"report", (out / "nowhere").string()});
  CHECK(bad.code == 2);
  CHECK(bad.err.find("no such file or directory") != std::string::npos);
  const Result tau = run_engine({"report", (out / "sweep").string(), "--tau", "CartPole-v1=x"});
  CHECK(tau.code == 2);
  CHECK(tau.err.find("--tau CartPole-v1=x: T must be a number") != std::string::npos);
}

TEST_CASE("default targets for the environments beyond the paper's") {
  TempDir out;
  const std::string configs = RLE_TEST_CONFIG_DIR, sweep = (out / "sweep").string();
  brief_sweep({configs + "/dqn_mountaincar.toml", "--grid", "env.plugin=mountain_car,mountain_car_continuous"}, sweep,
              600);
  brief_sweep({configs + "/dqn_pendulum.toml"}, sweep, 600);
  const Result r = run_engine({"report", sweep, "--reps", "100", "--out", (out / "report").string()});
  CAPTURE(r.err);
  REQUIRE(r.code == 0);
  for (const char* target : {"MountainCar-v0 min -200 tau -110", "MountainCarContinuous-v0 min", "Pendulum-v1 min"})
    CHECK(r.out.find(target) != std::string::npos);
  CHECK(r.out.find(" tau 90\n") != std::string::npos);
  CHECK(r.out.find(" tau -150") != std::string::npos);
}

TEST_CASE("runs are grouped by experiment: grid points and variants apart, per environment and over all") {
  TempDir out;
  const std::string configs = RLE_TEST_CONFIG_DIR, sweep = (out / "sweep").string();
  // The paper's DQN on two environments, a TQN grid of two values, a DQN variant on Acrobot only.
  brief_sweep({configs + "/dqn_cartpole.toml", configs + "/dqn_acrobot.toml"}, sweep, 800);
  brief_sweep({configs + "/tqn_cartpole.toml", "--grid", "network.heads=1,2"}, sweep, 800);
  brief_sweep({configs + "/ablations/dqn_acrobot_boltzmann.toml"}, sweep, 800);
  const Result r = run_engine({"report", sweep, "--reps", "100", "--out", (out / "report").string()});
  CAPTURE(r.err);
  REQUIRE(r.code == 0);
  const Csv aggregates((out / "report" / "aggregates.csv").string());
  for (const char* env : {"CartPole-v1", "Acrobot-v1", "all"}) CHECK(has(aggregates, "standard", env, "DQN"));
  CHECK(has(aggregates, "standard", "CartPole-v1", "TQN heads=1"));
  CHECK(has(aggregates, "standard", "CartPole-v1", "TQN heads=2"));
  CHECK_FALSE(has(aggregates, "standard", "CartPole-v1", "TQN"));
  CHECK(has(aggregates, "standard", "Acrobot-v1", "DQN boltzmann"));
  CHECK_FALSE(has(aggregates, "standard", "all", "DQN boltzmann"));
  CHECK_FALSE(has(aggregates, "standard", "all", "TQN heads=1"));
  CHECK(r.err.find("leaves out 'DQN boltzmann', run on Acrobot-v1 only") != std::string::npos);
  CHECK(r.err.find("leaves out 'TQN heads=1', run on CartPole-v1 only") != std::string::npos);
  const Csv all_pairs((out / "report" / "probability_of_improvement.csv").string());
  std::size_t standard_cartpole = 0;
  for (std::size_t i = 0; i < all_pairs.size(); ++i)
    standard_cartpole += all_pairs.at(i, "protocol") == "standard" && all_pairs.at(i, "env") == "CartPole-v1";
  CHECK(standard_cartpole == 6);  // every ordered pair of DQN, TQN heads=1, TQN heads=2

  // --compare: the pairs of the experiments named, in every scope where both ran.
  const Result c = run_engine(
      {"report", sweep, "--reps", "100", "--compare", "TQN heads=1,TQN heads=2", "--out", (out / "compared").string()});
  CAPTURE(c.err);
  REQUIRE(c.code == 0);
  const Csv pairs((out / "compared" / "probability_of_improvement.csv").string());
  REQUIRE(pairs.size() == 4);  // both orders, in the paper and the standard protocol on CartPole
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    CHECK(pairs.at(i, "env") == "CartPole-v1");
    CHECK(pairs.at(i, "x").rfind("TQN heads=", 0) == 0);
  }
  const Result unknown = run_engine({"report", sweep, "--compare", "DQN,TQN"});
  CHECK(unknown.code == 2);
  CHECK(unknown.err.find("no experiment 'TQN' among the runs") != std::string::npos);

  // engine table groups the same way.
  const Result t = run_engine({"table", sweep, "--episodes", "1"});
  CAPTURE(t.err);
  REQUIRE(t.code == 0);
  for (const char* row : {"CartPole-v1      DQN ", "CartPole-v1      TQN heads=1 ", "CartPole-v1      TQN heads=2 ",
                          "Acrobot-v1       DQN boltzmann "})
    CHECK(t.out.find(row) != std::string::npos);
}
