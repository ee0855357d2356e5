// Interrupted runs resume exactly; checkpoints, plugins and numbers that are not what they should
// be are refused with a clear error, never a crash.
#include <doctest/doctest.h>

#include <csignal>
#include <filesystem>
#include <fstream>

#include "../support/process.hpp"
#include "../support/resume.hpp"
#include "io/sha256.hpp"

namespace fs = std::filesystem;
using rle::test::read_file;
using rle::test::Result;
using rle::test::run_engine;
using rle::test::TempDir;

namespace {

using rle::test::check_identical;
using rle::test::interrupted_twice;
using rle::test::kConfigs;
using rle::test::run_args;

const std::string kHostile = RLE_TEST_HOSTILE_PLUGIN_DIR;

}  // namespace

TEST_CASE("SIGINT and SIGTERM checkpoint and exit 130/143; --resume is byte-identical (MLP and TQN)") {
  interrupted_twice("dqn_cartpole", 12000, 0.7, 0.3, SIGINT, 130);
  interrupted_twice("tqn_cartpole", 3000, 0.5, 0.2, SIGTERM, 143);
}

TEST_CASE("kill -9 loses at most checkpoint_interval steps; --resume is byte-identical") {
  interrupted_twice("dqn_cartpole", 12000, 0.9, 0.4, SIGKILL, 137);
}

TEST_CASE("--resume refuses what it cannot continue exactly") {
  TempDir out;
  const auto args = run_args("dqn_cartpole", out.path(), 12000);
  const fs::path dir = out / "dqn_cartpole" / "seed_1693526400";
  REQUIRE(run_engine(args, "", {SIGINT, 0.1, dir / "checkpoint.rle"}).code == 130);
  const std::string checkpoint = read_file(dir / "checkpoint.rle");

  auto refused = [&](const std::vector<std::string>& command, const std::string& needle) {
    const Result r = run_engine(command);
    CAPTURE(r.err);
    CHECK(r.code == 2);
    CHECK(r.err.find(needle) != std::string::npos);
  };
  refused({"run", "--resume", dir.string(), "--set", "agent.gamma=0.5"}, "takes no CONFIG, --set");
  refused({"run", "--resume", (out / "nowhere").string()}, "has no checkpoint to resume from");

  std::ofstream(dir / "checkpoint.rle", std::ios::binary) << checkpoint.substr(0, checkpoint.size() / 2);
  refused({"run", "--resume", dir.string()}, "checkpoint.rle: not an rle checkpoint, or truncated or corrupt");
  std::ofstream(dir / "checkpoint.rle", std::ios::binary) << "random bytes, not a checkpoint at all";
  refused({"run", "--resume", dir.string()}, "truncated or corrupt");

  // Whole, but of an earlier format: its digest is right, its magic is not this version's.
  const std::string magic = "rle checkpoint ";
  std::string older = checkpoint.substr(0, checkpoint.size() - 64);
  const std::size_t at = older.find(magic);
  REQUIRE(at != std::string::npos);
  older[at + magic.size()] = '4';
  std::ofstream(dir / "checkpoint.rle", std::ios::binary) << older + rle::engine::sha256_hex(older);
  refused({"run", "--resume", dir.string()}, "checkpoint.rle: not an rle checkpoint of this version");

  std::ofstream(dir / "checkpoint.rle", std::ios::binary) << checkpoint;
  const std::string config = read_file(dir / "config.toml");
  std::string edited = config;
  edited.replace(edited.find("batch_size = 64"), 15, "batch_size = 32");
  std::ofstream(dir / "config.toml") << edited;
  refused({"run", "--resume", dir.string()}, "written for another config or plugin version");

  std::ofstream(dir / "config.toml") << config;
  REQUIRE(run_engine({"run", "--resume", dir.string()}).code == 0);
  refused({"run", "--resume", dir.string()}, "is already complete");
}

TEST_CASE("a non-finite loss stops the run naming the step, and keeps the last checkpoint") {
  TempDir out;
  auto args = run_args("dqn_cartpole", out.path(), 5000);
  // Training starts after the first checkpoint (step 500); a huge step size blows the network up.
  args.insert(args.end(), {"--set", "agent.learning_rate=1e30", "--set", "agent.learning_starts=600"});
  const Result r = run_engine(args);
  CAPTURE(r.err);
  CHECK(r.code == 1);
  CHECK(r.err.find("error: step ") == 0);
  CHECK(r.err.find("non-finite") != std::string::npos);
  CHECK(fs::exists(out / "dqn_cartpole" / "seed_1693526400" / "checkpoint.rle"));
  CHECK_FALSE(fs::exists(out / "dqn_cartpole" / "seed_1693526400" / "summary.json"));
}

TEST_CASE("hostile plugins: a clear error naming the plugin, never a crash") {
  auto hostile = [&](const std::string& table, const std::string& mode, int code, const std::string& needle) {
    CAPTURE(mode);
    TempDir out;
    const std::string plugin = table == "env" ? "hostile_env" : table == "network" ? "hostile_net" : "hostile_" + table;
    const std::string config = std::string(table == "env" ? "" : "[env]\nplugin = \"cartpole\"\n") + "[" + table +
                               "]\nplugin = \"" + plugin + "\"\nmode = \"" + mode + "\"\n";
    const auto file =
        out.write("hostile.toml",
                  "[experiment]\ntotal_timesteps = 200\neval_episodes = 1\ncheckpoint_interval = 100\n[agent]\n"
                  "learning_starts = 10\n" +
                      config);
    const Result r = run_engine({"run", file.string(), "--plugin-path", kHostile, "--out", (out / "runs").string()});
    CAPTURE(r.err);
    CHECK(r.code == code);
    CHECK(r.err.find(needle) != std::string::npos);
    CHECK(r.err_lines().size() == 1);
    if (code == 2) CHECK_FALSE(fs::exists(out / "runs" / "hostile"));  // refused before anything is written
  };
  hostile("env", "throw", 2, "environment plugin 'hostile_env' failed to build: the factory refuses");
  // Past the contracts a plugin can break as its author misreads them: foreign exceptions, specs,
  // batches.
  hostile("env", "throw_int", 2,
          "error: environment plugin 'hostile_env' failed to build: it threw something that is not a std::exception");
  hostile("env", "step_throws_int", 1,
          "error: step 5: environment plugin 'hostile_env' step() failed: it threw something that is not a "
          "std::exception");
  hostile("env", "bad_bounds", 2,
          "error: environment plugin 'hostile_env' has an unusable spec: observation low and high have 2 and 2 entries "
          "for a shape of 4 elements");
  hostile("env", "inverted_bounds", 2, "observation low[2] = 2 is not <= high[2] = 1");
  hostile("replay", "half_batch", 1,
          "error: step 12: replay plugin 'hostile_replay' sample() returned a batch with size 16, asked for 32");
  hostile("replay", "short_rewards", 1,
          "replay plugin 'hostile_replay' sample() returned a batch with rewards 1 entries, expected 32");
  hostile("replay", "discount_7", 1, "returned a batch with discounts[0] = 7, not in [0, 1]");
  hostile("replay", "negative_weight", 1, "returned a batch with weights[3] = -1, not finite and >= 0");
  hostile("replay", "sample_throws_int", 1,
          "replay plugin 'hostile_replay' sample() failed: it threw something that is not a std::exception");
  hostile("env", "nan_obs", 1,
          "error: step 5: environment plugin 'hostile_env' step() returned a non-finite observation");
  hostile("env", "nan_reward", 1,
          "error: step 5: environment plugin 'hostile_env' step() returned a non-finite reward (nan)");
  hostile("env", "wrong_size", 1, "step() returned 3 observation values, its spec says 4");
  hostile("env", "bad_reset", 1, "reset() returned 2 observation values, its spec says 4");
  hostile("network", "wrong_shape", 2,
          "error: network plugin 'hostile_net' forward() maps 2 observations to [2, 3], expected [2, 2]");
  hostile("network", "throw", 2, "network plugin 'hostile_net' failed to build: no network today");
  hostile("explorer", "out_of_range", 1,
          "error: step 100: explorer plugin 'hostile_explorer' act() chose action 2, not in [0, 2)");
  // Past the four found from outside: every other call and value.
  hostile("explorer", "nan_value", 1,
          "error: step 51: explorer plugin 'hostile_explorer' value() returned a schedule value of nan");
  hostile("explorer", "bad_name", 2,
          "error: explorer plugin 'hostile_explorer' value_name() names its schedule value 'eps,ilon', not 1 to 64 "
          "letters, digits or _ (a CSV column)");
  hostile("network", "batch_shape", 1,
          "error: step 12: network plugin 'hostile_net' forward() maps 32 observations to [32, 3], expected [32, 2]");
  hostile("network", "noise_throws_int", 1,
          "error: step 1: network plugin 'hostile_net' resample_noise() failed: it threw something that is not a "
          "std::exception");
  hostile("replay", "save_throws_int", 1,
          "error: step 100: replay plugin 'hostile_replay' save() failed: it threw something that is not a "
          "std::exception");
}

TEST_CASE("calls outside the training loop name the plugin too: evaluation, checkpoint restore") {
  TempDir out;
  const auto file =
      out.write("h.toml",
                "[experiment]\nname = \"h\"\ntotal_timesteps = 100000\neval_episodes = 1\n"
                "checkpoint_interval = 100\n[agent]\nlearning_starts = 10\n[env]\nplugin = \"hostile_env\"\n"
                "[replay]\nplugin = \"hostile_replay\"\nmode = \"load_throws\"\n");
  const fs::path dir = out / "runs" / "h" / "seed_0";
  const std::vector<std::string> run = {"run",   file.string(),           "--plugin-path", kHostile,
                                        "--out", (out / "runs").string(), "--seed",        "0"};
  REQUIRE(run_engine(run, "", {SIGINT, 0.0, dir / "checkpoint.rle"}).code == 130);
  Result r = run_engine({"run", "--resume", dir.string(), "--plugin-path", kHostile});
  CAPTURE(r.err);
  CHECK(r.code == 2);
  CHECK(r.err.find("error: replay plugin 'hostile_replay' load() of " + (dir / "checkpoint.rle").string() +
                   " failed: these bytes are not mine") != std::string::npos);
  CHECK(r.err_lines().size() == 1);

  std::string config = read_file(dir / "config.toml");
  const auto mode = config.find("mode = \"none\"");
  REQUIRE(mode != std::string::npos);
  config.replace(mode, 13, "mode = \"step_throws_int\"");
  std::ofstream(dir / "config.toml") << config;
  r = run_engine({"eval", dir.string(), "--model", "best", "--plugin-path", kHostile});
  CAPTURE(r.err);
  CHECK(r.code == 1);
  CHECK(r.err.find("error: environment plugin 'hostile_env' step() in evaluation failed: it threw something that is "
                   "not a std::exception") != std::string::npos);
  CHECK(r.err_lines().size() == 1);
}

TEST_CASE("empty, random-bytes and truncated files are refused") {
  TempDir dir;
  dir.write("plugins/empty.so", "");
  std::string noise;
  for (int i = 0; i < 4096; ++i) noise += static_cast<char>((i * 7919) % 251);
  dir.write("noise/noise.so", noise);
  for (const char* sub : {"plugins", "noise"}) {
    const Result r = run_engine({"validate", kConfigs + "/dqn_cartpole.toml", "--plugin-path", (dir / sub).string()});
    CHECK(r.code == 2);
    CHECK(r.err.find("rejected: cannot be loaded") != std::string::npos);
  }
  TempDir out;
  REQUIRE(run_engine({"run", kConfigs + "/dqn_acrobot.toml", "--out", out.path().string(), "--set",
                      "experiment.total_timesteps=600", "--set", "experiment.eval_episodes=0"})
              .code == 0);
  const fs::path run = out / "dqn_acrobot" / "seed_1693526400";
  const std::string model = read_file(run / "model_final.pt");
  std::ofstream(run / "model_final.pt", std::ios::binary) << model.substr(0, model.size() / 3);
  const Result r = run_engine({"export", run.string()});
  CHECK(r.code == 2);
  CHECK(r.err.find("model_final.pt: its bytes do not match its SHA-256") != std::string::npos);
  // Without its digest (a model of an engine before them), the reader itself refuses it.
  fs::remove(run / "model_final.pt.sha256");
  const Result unchecked = run_engine({"export", run.string()});
  CHECK(unchecked.code == 2);
  CHECK(unchecked.err.find("model_final.pt: not a model file for this network") != std::string::npos);
}

TEST_CASE("a full disk stops the run with an error naming the file, and loses nothing already written") {
  TempDir straight, out;
  const auto args = run_args("dqn_cartpole", out.path(), 6000);
  const fs::path a = straight / "dqn_cartpole" / "seed_1693526400", b = out / "dqn_cartpole" / "seed_1693526400";
  REQUIRE(run_engine(run_args("dqn_cartpole", straight.path(), 6000)).code == 0);
  REQUIRE(run_engine(args, "", {SIGINT, 0.2, b / "checkpoint.rle"}).code == 130);
  const std::string checkpoint = read_file(b / "checkpoint.rle");

  // A file-size limit stands in for a full disk: a write past it fails (EFBIG) as one past the end
  // of a disk does (ENOSPC), without privileges. SIGXFSZ ignored: the write fails, the process lives.
  // 256 blocks (dash counts 512 bytes) hold the records but not the next checkpoint.
  const Result r = run_engine({"run", "--resume", b.string()}, "trap '' XFSZ; ulimit -f 256;");
  CAPTURE(r.err);
  CHECK(r.code == 1);
  CHECK(r.err.find(": cannot write: File too large") != std::string::npos);
  CHECK(r.err.find(b.string()) != std::string::npos);
  CHECK(r.err_lines().size() == 1);
  CHECK(read_file(b / "checkpoint.rle") == checkpoint);  // the last good checkpoint is kept whole
  for (const auto& entry : fs::directory_iterator(b)) CHECK(entry.path().extension() != ".tmp");
  CHECK_FALSE(fs::exists(b / "summary.json"));

  // With room again, the run resumes from that checkpoint and ends as if nothing had happened.
  REQUIRE(run_engine({"run", "--resume", b.string()}).code == 0);
  check_identical(a, b);
}

TEST_CASE("an output directory that cannot be created is a clear error") {
  TempDir dir;
  const auto file = dir.write("file", "not a directory\n");
  const Result r = run_engine(run_args("dqn_cartpole", file / "runs", 600));
  CAPTURE(r.err);
  CHECK(r.code == 2);
  CHECK(r.err.find((file / "runs").string()) != std::string::npos);
  CHECK(r.err_lines().size() == 1);
}
