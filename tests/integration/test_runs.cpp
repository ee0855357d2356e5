// What `engine run` writes, and that the same config and seed give the same records.
#include <doctest/doctest.h>

#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "../support/process.hpp"
#include "io/run_files.hpp"
#include "io/tensorboard.hpp"

namespace fs = std::filesystem;
using namespace rle::engine;
using rle::test::read_file;
using rle::test::run_engine;
using rle::test::TempDir;

namespace {

const std::string kConfigs = RLE_TEST_CONFIG_DIR;

// A short CartPole run that trains from step 100 on: a few thousand steps, a few hundred updates.
fs::path short_run(const TempDir& out, std::vector<std::string> extra = {}) {
  std::vector<std::string> args = {"run",   kConfigs + "/dqn_cartpole.toml",
                                   "--out", out.path().string(),
                                   "--set", "experiment.total_timesteps=3000",
                                   "--set", "agent.learning_starts=100",
                                   "--set", "agent.train_freq=4",
                                   "--set", "experiment.eval_episodes=3"};
  args.insert(args.end(), extra.begin(), extra.end());
  const auto r = run_engine(args);
  CAPTURE(r.err);
  REQUIRE(r.code == 0);
  fs::path dir;
  for (const auto& e : fs::recursive_directory_iterator(out.path()))
    if (e.path().filename() == RunFiles::kSummary) dir = e.path().parent_path();
  REQUIRE(!dir.empty());
  return dir;
}

}  // namespace

TEST_CASE("a run directory holds the resolved config, records, summary and models") {
  TempDir out;
  const RunFiles run(short_run(out));
  CHECK(run.dir() == out.path() / "dqn_cartpole" / "seed_1693526400");
  for (const auto& f : {run.config(), run.episodes(), run.updates(), run.final_eval(), run.summary(), run.model("best"),
                        run.model("final")})
    CHECK(fs::is_regular_file(f));

  // The resolved config is itself a valid config.
  const auto v = run_engine({"validate", run.config().string()});
  CHECK(v.code == 0);
  CHECK(read_file(run.config()).find("learning_starts = 100\n") != std::string::npos);

  const auto episodes = read_rows<EpisodeRow>(run.episodes());
  REQUIRE(episodes.size() > 10);
  std::int64_t previous_step = 0, steps = 0;
  for (std::size_t i = 0; i < episodes.size(); ++i) {
    CHECK(episodes[i].episode == static_cast<std::int64_t>(i));
    CHECK(episodes[i].episode_return == episodes[i].length);  // CartPole pays 1 per step
    CHECK(episodes[i].step == previous_step + episodes[i].length);
    previous_step = episodes[i].step;
    steps += episodes[i].length;
  }
  CHECK(steps <= 3000);

  // Training rounds at t = 100, 104, ..., 3000 (t counts steps taken), one gradient step each.
  const auto updates = read_rows<UpdateRow>(run.updates());
  CHECK(updates.size() == (3000 - 100) / 4 + 1);
  CHECK(updates[0].step == 100);
  CHECK(CsvTable(run.updates()).has("epsilon"));
  CHECK(updates.back().explore_value == doctest::Approx(0.04));

  const Summary summary = read_summary(run.summary());
  CHECK(summary.parameter_count == 67586);
  CHECK(summary.total_timesteps == 3000);
  CHECK(summary.timing.steps_per_second > 0);
  CHECK(summary.timing.wall_time_s > 0);
  CHECK(summary.plugin("network").sha256.size() == 64);
  CHECK_FALSE(summary.versions.fingerprint.empty());
  CHECK(summary.best_model.rule == "train_episode");
  CHECK(summary.eval.episodes == 3);
  CHECK(read_rows<EvalEpisodeRow>(run.final_eval()).size() == 3);
}

// Every file a run writes, read back through io/run_files.hpp and written again, is the same bytes:
// the writers and the readers keep to the one definition.
TEST_CASE("every run-directory file reads back through its definition and writes back byte for byte") {
  TempDir out;
  const RunFiles run(short_run(out, {"--set", "experiment.total_timesteps=1500", "--set", "experiment.eval_freq=500",
                                     "--set", "experiment.eval_freq_episodes=2"}));
  REQUIRE(run_engine({"eval", run.dir().string(), "--model", "best", "--episodes", "2"}).code == 0);
  CHECK(csv_text(read_rows<EpisodeRow>(run.episodes())) == read_file(run.episodes()));
  CHECK(csv_text(read_rows<UpdateRow>(run.updates()), "epsilon") == read_file(run.updates()));
  CHECK(csv_text(read_rows<EvaluationRow>(run.evaluations())) == read_file(run.evaluations()));
  CHECK(csv_text(read_rows<EvalEpisodeRow>(run.final_eval())) == read_file(run.final_eval()));
  CHECK(csv_text(read_rows<EvalEpisodeRow>(run.eval("best"))) == read_file(run.eval("best")));
  const auto trace = read_rows<TraceRow>(run.trace("best"));
  CHECK(trace.size() > 10);
  CHECK(csv_text(trace) == read_file(run.trace("best")));
  const Summary summary = read_summary(run.summary());
  CHECK(summary_json(summary) == read_file(run.summary()));
  CHECK(summary.evaluations->count == 3);
  CHECK(summary.plugins.size() == 4);
  CHECK(summary.plugins[0].first == "env");  // as written
  CHECK(summary.timing.profile_s.size() == 10);

  // A reader refuses what is not its file, naming it and the line.
  const auto bad = out.write("episodes.csv", "episode,step,return,length,terminated,truncated\n0,12,x,12,1,0\n");
  CHECK_THROWS_WITH_AS(read_rows<EpisodeRow>(bad), (bad.string() + ":2: column 'return': 'x' is not a number").c_str(),
                       BadInput);
  const auto short_row = out.write("short.csv", "episode,return,length\n0,1\n");
  CHECK_THROWS_WITH_AS(read_rows<EvalEpisodeRow>(short_row),
                       (short_row.string() + ":2: 2 cells, expected 3 (the header's)").c_str(), BadInput);
  CHECK_THROWS_WITH_AS(read_rows<TraceRow>(run.final_eval()),
                       (run.final_eval().string() + ": no column 't' (its header is episode,return,length)").c_str(),
                       BadInput);
}

TEST_CASE("same config and seed: byte-identical records and models; another seed differs") {
  TempDir a, b, c;
  const fs::path da = short_run(a), db = short_run(b), dc = short_run(c, {"--seed", "7"});
  for (const char* f : {"episodes.csv", "updates.csv", "eval.csv", "config.toml", "model_final.pt", "model_best.pt"}) {
    CAPTURE(f);
    CHECK(read_file(da / f) == read_file(db / f));
  }
  CHECK(read_file(da / "episodes.csv") != read_file(dc / "episodes.csv"));
  CHECK(read_file(da / "updates.csv") != read_file(dc / "updates.csv"));
}

TEST_CASE("gradient_steps, learning_starts and train_freq set the number of updates") {
  TempDir a, b, c;
  // 128 gradient steps per round, rounds at t = 256, 512, ..., 2816 (>= learning_starts 200).
  const auto many =
      read_rows<UpdateRow>(RunFiles(short_run(a, {"--set", "agent.gradient_steps=128", "--set", "agent.train_freq=256",
                                                  "--set", "agent.learning_starts=200"}))
                               .updates());
  CHECK(many.size() == 11 * 128);
  // -1: as many gradient steps as environment steps since the last round.
  const auto all = read_rows<UpdateRow>(
      RunFiles(short_run(b, {"--set", "agent.gradient_steps=-1", "--set", "agent.train_freq=10"})).updates());
  CHECK(all.size() == ((3000 - 100) / 10 + 1) * 10);
  // Training never starts.
  const auto none = read_rows<UpdateRow>(RunFiles(short_run(c, {"--set", "agent.learning_starts=5000"})).updates());
  CHECK(none.size() == 0);
}

TEST_CASE("the engine's time limit truncates episodes") {
  TempDir out;
  const auto episodes =
      read_rows<EpisodeRow>(RunFiles(short_run(out, {"--set", "env.max_episode_steps=12"})).episodes());
  bool saw_truncation = false;
  for (const auto& e : episodes) {
    CHECK(e.length <= 12);
    if (e.truncated) {
      CHECK(e.length == 12);
      saw_truncation = true;
    }
  }
  CHECK(saw_truncation);
}

TEST_CASE("double_q, the loss and bootstrapping on truncation change the updates") {
  TempDir a, b, c, d;
  const auto plain = read_file(short_run(a) / "updates.csv");
  CHECK(plain != read_file(short_run(b, {"--set", "agent.double_q=true"}) / "updates.csv"));
  CHECK(plain != read_file(short_run(c, {"--set", "agent.loss=huber"}) / "updates.csv"));
  // With a 12-step cap most CartPole episodes are truncated, so bootstrapping changes the targets.
  TempDir e;
  const auto capped = read_file(short_run(d, {"--set", "env.max_episode_steps=12"}) / "updates.csv");
  CHECK(capped !=
        read_file(short_run(e, {"--set", "env.max_episode_steps=12", "--set", "agent.bootstrap_on_truncation=true"}) /
                  "updates.csv"));
}

TEST_CASE("engine export and import move a run's model as a named-tensor state dict") {
  TempDir out;
  const auto r = run_engine({"run", kConfigs + "/dqn_acrobot.toml", "--out", out.path().string(), "--set",
                             "experiment.total_timesteps=1100", "--set", "experiment.eval_episodes=0"});
  REQUIRE(r.code == 0);
  const fs::path dir = out / "dqn_acrobot" / "seed_1693526400";
  const auto exported = run_engine({"export", dir.string()});
  REQUIRE(exported.code == 0);
  CHECK(exported.out.find("{\"n_parameters\": 68355, \"state_dict\": {\n  \"fc1.weight\": {\"shape\": [256, 6], ") ==
        0);

  const auto file = out.write("state_dict.json", exported.out);
  const auto imported = run_engine({"import", dir.string(), file.string(), "--model", "copy"});
  CAPTURE(imported.err);
  REQUIRE(imported.code == 0);
  CHECK(run_engine({"export", dir.string(), "--model", "copy"}).out == exported.out);
  CHECK(run_engine({"export", dir.string(), "--model", "best", "--out", (out / "best.json").string()}).code == 0);
  CHECK(read_file(out / "best.json").find("\"fc3.bias\": {\"shape\": [3]") != std::string::npos);

  // Refusals: an existing model, a tensor of the wrong shape, malformed JSON, a missing model.
  const auto again = run_engine({"import", dir.string(), file.string(), "--model", "copy"});
  CHECK(again.code == 2);
  CHECK(again.err.find("model_copy.pt already exists") != std::string::npos);
  std::string wrong = exported.out;
  wrong.replace(wrong.find("[256, 6]"), 8, "[256, 7]");
  const auto bad_shape = run_engine({"import", dir.string(), out.write("wrong.json", wrong).string(), "--model", "x"});
  CHECK(bad_shape.code == 2);
  CHECK(bad_shape.err.find("tensor 'fc1.weight' has shape [256, 7], the network's is [256, 6]") != std::string::npos);
  const auto malformed = run_engine({"import", dir.string(), out.write("bad.json", "{\"state_dict\": [1,").string()});
  CHECK(malformed.code == 2);
  CHECK(malformed.err.find("bad.json: malformed JSON") != std::string::npos);
  CHECK_FALSE(fs::exists(dir / "model_x.pt"));
  CHECK_FALSE(fs::exists(dir / "model_imported.pt"));
  const auto missing = run_engine({"export", dir.string(), "--model", "nope"});
  CHECK(missing.code == 2);
  CHECK(missing.err.find("model_nope.pt: no such model file") != std::string::npos);
}

TEST_CASE("every run writes TensorBoard scalars under the paper's tags, equal to its records") {
  TempDir out;
  const fs::path dir = short_run(out);
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir / "tensorboard")) files.push_back(e.path());
  REQUIRE(files.size() == 1);
  CHECK(files[0].filename().string().rfind("events.out.tfevents.", 0) == 0);
  const auto scalars = read_scalars(files[0]);
  const auto episodes = read_rows<EpisodeRow>(RunFiles(dir).episodes());
  const auto updates = read_rows<UpdateRow>(RunFiles(dir).updates());
  std::vector<Scalar> score, loss, q_values, epsilon, length;
  for (const auto& s : scalars) {
    if (s.tag == "charts/score") score.push_back(s);
    if (s.tag == "charts/length") length.push_back(s);
    if (s.tag == "charts/loss") loss.push_back(s);
    if (s.tag == "charts/q_values") q_values.push_back(s);
    if (s.tag == "charts/epsilon") epsilon.push_back(s);
  }
  REQUIRE(score.size() == episodes.size());
  CHECK(length.size() == episodes.size());
  CHECK(epsilon.size() == episodes.size());
  for (std::size_t i = 0; i < episodes.size(); ++i) {
    CHECK(score[i].step == static_cast<std::int64_t>(i));  // the paper's x-axis: the episode index
    CHECK(score[i].value == static_cast<float>(episodes[i].episode_return));
    CHECK(epsilon[i].step == episodes[i].step);
  }
  REQUIRE(loss.size() == updates.size());
  CHECK(q_values.size() == updates.size());
  for (std::size_t i = 0; i < updates.size(); ++i) {
    CHECK(loss[i].step == updates[i].step);
    CHECK(loss[i].value == static_cast<float>(updates[i].loss));
    CHECK(q_values[i].value == static_cast<float>(updates[i].q_mean));
  }
}

// Over a short run, and for the TQN in the paper's train mode too (the fast path draws forward()'s
// dropout masks). Over 50,000 steps a near-tie can flip one greedy action (seen once on
// dqn_cartpole_zoo seed 2, at episode 287), after which the runs differ.
TEST_CASE("the networks' batch-1 fast paths leave a short run's records unchanged (MLP; TQN in eval and train mode)") {
  for (const auto& [config, eval_mode] :
       {std::pair{"dqn_cartpole", "true"}, std::pair{"tqn_acrobot", "true"}, std::pair{"tqn_acrobot", "false"}}) {
    CAPTURE(config);
    CAPTURE(eval_mode);
    std::string records[2];
    for (int fast = 0; fast < 2; ++fast) {
      TempDir out;
      const auto r = run_engine({"run", kConfigs + "/" + config + ".toml", "--out", out.path().string(), "--set",
                                 "experiment.total_timesteps=1500", "--set", "agent.learning_starts=100", "--set",
                                 std::string("agent.eval_mode=") + eval_mode, "--set", "experiment.eval_episodes=2",
                                 "--set", std::string("agent.fast_act=") + (fast ? "true" : "false")});
      REQUIRE(r.code == 0);
      const fs::path dir = out / config / "seed_1693526400";
      records[fast] = read_file(dir / "episodes.csv") + read_file(dir / "updates.csv") + read_file(dir / "eval.csv");
    }
    CHECK(records[0] == records[1]);
  }
}

TEST_CASE("greedy evaluations during training: their count and steps, logged, deterministic, training unchanged") {
  TempDir plain, evaluated, again;
  const std::vector<std::string> brief = {"--set", "experiment.total_timesteps=1500"};
  std::vector<std::string> evaluations = brief;
  evaluations.insert(evaluations.end(),
                     {"--set", "experiment.eval_freq=500", "--set", "experiment.eval_freq_episodes=2"});
  const fs::path a = short_run(plain, brief), b = short_run(evaluated, evaluations), c = short_run(again, evaluations);
  CHECK_FALSE(fs::exists(a / "evals.csv"));
  const auto evals = read_rows<EvaluationRow>(RunFiles(b).evaluations());
  REQUIRE(evals.size() == 3);
  for (std::size_t i = 0; i < 3; ++i) {
    CHECK(evals[i].evaluation == static_cast<std::int64_t>(i));
    CHECK(evals[i].step == 500 * static_cast<std::int64_t>(i + 1));
    CHECK(evals[i].mean_length >= 8);  // CartPole: at least 8 steps, 1 per step
    CHECK(evals[i].mean_return == evals[i].mean_length);
  }
  CHECK(read_file(b / "evals.csv") == read_file(c / "evals.csv"));
  // In eval mode the network draws nothing while it is evaluated: training is the same run.
  for (const char* f : {"episodes.csv", "updates.csv", "model_final.pt", "model_best.pt", "eval.csv"}) {
    CAPTURE(f);
    CHECK(read_file(a / f) == read_file(b / f));
  }
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(b / "tensorboard")) files.push_back(e.path());
  REQUIRE(files.size() == 1);
  std::vector<Scalar> logged;
  for (const auto& s : read_scalars(files[0]))
    if (s.tag == "eval/mean_return") logged.push_back(s);
  REQUIRE(logged.size() == 3);
  CHECK(logged[2].step == 1500);
  CHECK(logged[2].value == static_cast<float>(evals[2].mean_return));
  CHECK(read_summary(RunFiles(b).summary()).evaluations->count == 3);
}

TEST_CASE("agent.best_model = \"eval\": model_best.pt is the model of the best evaluation") {
  TempDir by_eval, refused;
  const fs::path dir = short_run(by_eval, {"--set", "experiment.total_timesteps=1500", "--set",
                                           "experiment.eval_freq=500", "--set", "agent.best_model=\"eval\""});
  const std::string summary = read_file(dir / "summary.json");
  CHECK(summary.find("\"rule\": \"eval\"") != std::string::npos);
  CHECK(fs::exists(dir / "model_best.pt"));
  const auto r = run_engine(
      {"run", kConfigs + "/dqn_cartpole.toml", "--out", refused.path().string(), "--set", "agent.best_model=\"eval\""});
  CHECK(r.code == 2);
  CHECK(r.err.find("agent.best_model = \"eval\" needs evaluations during training: set experiment.eval_freq") !=
        std::string::npos);
}

// Flips `count` bytes of a file at places drawn from a fixed seed.
void flip_bytes(const fs::path& file, int count) {
  std::string bytes = read_file(file);
  std::uint64_t state = 88172645463325252ull;
  for (int i = 0; i < count; ++i) {
    state ^= state << 13, state ^= state >> 7, state ^= state << 17;
    bytes[state % bytes.size()] ^= static_cast<char>(1 + state % 255);
  }
  std::ofstream(file, std::ios::binary) << bytes;
}

TEST_CASE("model files prove they are whole: their SHA-256 beside them and in the summary; a damaged one is refused") {
  TempDir out;
  const RunFiles run(short_run(out));
  const Summary summary = read_summary(run.summary());
  REQUIRE(summary.models.size() == 2);
  for (const auto& [file, sha256] : summary.models) {
    CAPTURE(file);
    const auto model = run.dir() / file;
    CHECK(read_file(model.string() + ".sha256") == sha256 + "  " + file + "\n");
    CHECK(std::system(("cd '" + run.dir().string() + "' && sha256sum --quiet -c '" + file + ".sha256'").c_str()) == 0);
  }
  // 20 bytes flipped in each model: every command that reads it refuses it in one line.
  flip_bytes(run.model("final"), 20);
  flip_bytes(run.model("best"), 20);
  const std::string damaged = "model_final.pt: its bytes do not match its SHA-256 (model_final.pt.sha256)";
  for (const auto& command :
       {std::vector<std::string>{"eval", run.dir().string(), "--model", "final"},
        std::vector<std::string>{"export", run.dir().string(), "--model", "final"},
        std::vector<std::string>{"table", out.path().string(), "--model", "final", "--episodes", "2"},
        std::vector<std::string>{"report", out.path().string(), "--score", "best", "--reps", "100", "--out",
                                 (out / "report").string()}}) {
    CAPTURE(command[0]);
    const auto r = run_engine(command);
    CHECK(r.code == 2);
    CHECK(r.err.find(command[0] == "report" ? "model_best.pt: its bytes do not match" : damaged) != std::string::npos);
    CHECK(r.err_lines().size() == 1);
  }
  CHECK_FALSE(fs::exists(run.eval("final")));
  // A model of an engine before digests is read, with a warning.
  TempDir old;
  const RunFiles older(short_run(old));
  fs::remove(older.model("final").string() + ".sha256");
  const auto r = run_engine({"eval", older.dir().string(), "--model", "final", "--episodes", "1"});
  CHECK(r.code == 0);
  CHECK(r.err.find("has no SHA-256 beside it") != std::string::npos);
}

TEST_CASE("--resume refuses a damaged best model; engine import refuses values that are not finite float32s") {
  TempDir out;
  auto args = std::vector<std::string>{
      "run",   kConfigs + "/dqn_cartpole.toml",    "--out", out.path().string(),
      "--set", "experiment.total_timesteps=20000", "--set", "experiment.checkpoint_interval=1000"};
  const fs::path dir = out / "dqn_cartpole" / "seed_1693526400";
  REQUIRE(run_engine(args, "", {SIGINT, 0.0, dir / "checkpoint.rle"}).code == 130);
  REQUIRE(fs::exists(dir / "model_best.pt"));
  flip_bytes(dir / "model_best.pt", 20);
  const auto resumed = run_engine({"run", "--resume", dir.string()});
  CHECK(resumed.code == 2);
  CHECK(resumed.err.find("model_best.pt: its bytes do not match its SHA-256") != std::string::npos);

  const auto exported = run_engine({"export", (out / "nowhere").string()});
  CHECK(exported.code == 2);
  TempDir done;
  const RunFiles run(short_run(done));
  std::string state = run_engine({"export", run.dir().string()}).out;
  const auto at = state.find("\"values\": [") + 11;
  state.replace(at, state.find(',', at) - at, "1e39");
  const auto file = done.write("overflow.json", state);
  const auto imported = run_engine({"import", run.dir().string(), file.string(), "--model", "x"});
  CHECK(imported.code == 2);
  CHECK(imported.err.find("tensor 'fc1.weight' value 0 (1e+39) is not a finite float32") != std::string::npos);
  CHECK_FALSE(fs::exists(run.model("x")));
}
