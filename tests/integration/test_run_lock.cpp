// One writer per run directory (io/run_lock.hpp), through the real binary with processes that race:
// every second writer is refused at once naming the directory and the holder, the holder's records
// are untouched, a killed holder releases the lock, two resumes of one run leave one run.
#include <doctest/doctest.h>

#include <csignal>
#include <filesystem>

#include "../support/resume.hpp"

namespace fs = std::filesystem;
using namespace rle::test;

namespace {

// The message of a refused second writer.
std::string refusal(const fs::path& dir, pid_t holder) {
  return "run directory " + dir.string() + " is being written by process " + std::to_string(holder);
}

}  // namespace

TEST_CASE("a second writer of a run directory is refused at once, naming it and the holder; the holder goes on") {
  TempDir out, reference, elsewhere;
  // Long enough (about 12 s) for every second writer below to find it at work.
  const auto args = run_args("dqn_acrobot", out.path(), 100000);
  const fs::path dir = out / "dqn_acrobot" / "seed_1693526400";
  Background holder(args);
  REQUIRE(holder.wait_for(dir / "config.toml"));
  const std::string refused = refusal(dir, holder.pid());

  std::vector<std::string> overwrite = args;
  overwrite.push_back("--overwrite");
  const auto json = elsewhere.write("state.json", "{}");
  for (const auto& second : {overwrite, args, std::vector<std::string>{"run", "--resume", dir.string()},
                             std::vector<std::string>{"eval", dir.string(), "--model", "final"},
                             std::vector<std::string>{"import", dir.string(), json.string(), "--model", "x"}}) {
    CAPTURE(second[0]);
    const Result r = run_engine(second);
    CHECK(r.code == 2);
    CHECK(r.err.find(refused) != std::string::npos);
    CHECK(r.err_lines().size() == 1);
  }
  // A sweep skips the run and says so (its other run goes ahead), and fails for it.
  const Result sweep = run_engine({"sweep", kConfigs + "/dqn_acrobot.toml", kConfigs + "/dqn_cartpole.toml", "--out",
                                   out.path().string(), "--set", "experiment.total_timesteps=3000", "--set",
                                   "agent.learning_starts=100", "--set", "agent.train_freq=4", "--set",
                                   "experiment.eval_episodes=3", "--set", "experiment.checkpoint_interval=500"});
  CHECK(sweep.code == 1);
  CHECK(sweep.out.find("skipped (process " + std::to_string(holder.pid()) + " writes it)") != std::string::npos);
  CHECK(fs::exists(out / "dqn_cartpole" / "seed_1693526400" / "summary.json"));

  const Result first = holder.wait();
  CAPTURE(first.err);
  REQUIRE(first.code == 0);
  REQUIRE(run_engine(run_args("dqn_acrobot", reference.path(), 100000)).code == 0);
  check_identical(dir, reference / "dqn_acrobot" / "seed_1693526400");
  // Once it is done, the directory is free again.
  CHECK(run_engine({"eval", dir.string(), "--model", "final", "--episodes", "1"}).code == 0);
}

TEST_CASE("a writer killed with SIGKILL releases the run directory: --resume continues, byte for byte") {
  TempDir out, reference;
  const auto args = run_args("dqn_acrobot", out.path(), 4000);
  const fs::path dir = out / "dqn_acrobot" / "seed_1693526400";
  Background holder(args);
  REQUIRE(holder.wait_for(dir / "checkpoint.rle"));
  holder.signal(SIGKILL);
  CHECK(holder.wait().code == 128 + SIGKILL);
  const Result resumed = run_engine({"run", "--resume", dir.string()});
  CAPTURE(resumed.err);
  REQUIRE(resumed.code == 0);
  REQUIRE(run_engine(run_args("dqn_acrobot", reference.path(), 4000)).code == 0);
  check_identical(dir, reference / "dqn_acrobot" / "seed_1693526400");
}

TEST_CASE("two resumes of one stopped run race: one continues it, the other is refused; one run results") {
  TempDir out, reference;
  const auto args = run_args("dqn_acrobot", out.path(), 4000);
  const fs::path dir = out / "dqn_acrobot" / "seed_1693526400";
  const Result stopped = run_engine(args, "", {SIGINT, 0.0, dir / "checkpoint.rle"});
  REQUIRE(stopped.code == 130);
  Background a({"run", "--resume", dir.string()}), b({"run", "--resume", dir.string()});
  const Result ra = a.wait(), rb = b.wait();
  CAPTURE(ra.err);
  CAPTURE(rb.err);
  CHECK(((ra.code == 0 && rb.code == 2) || (ra.code == 2 && rb.code == 0)));
  const Result& loser = ra.code == 2 ? ra : rb;
  CHECK(loser.err.find("is being written by process") != std::string::npos);
  REQUIRE(run_engine(run_args("dqn_acrobot", reference.path(), 4000)).code == 0);
  check_identical(dir, reference / "dqn_acrobot" / "seed_1693526400");
}
