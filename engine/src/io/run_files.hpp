// The files of a run directory, defined once: their names, the columns and types of the CSV
// records, and the fields of summary.json. Every writer (train/) and reader (report, table, sweep,
// eval, the tools and the tests) goes through these definitions; a column renamed here is renamed
// everywhere, and what a reader needs and a writer no longer writes does not compile.
//
//   RUN_DIR = OUT/NAME/seed_SEED
//     config.toml            the resolved config
//     episodes.csv           EpisodeRow per training episode
//     updates.csv            UpdateRow per gradient step
//     evals.csv              EvaluationRow per greedy evaluation during training (experiment.eval_freq)
//     eval.csv               EvalEpisodeRow per greedy episode of the final model, at the end of training
//     eval_MODEL.csv         EvalEpisodeRow per greedy episode of `engine eval --model MODEL` (and table)
//     eval_MODEL_trace.csv   TraceRow per step of those episodes
//     summary.json           Summary: written last, so its presence marks a finished run
//     model_best.pt, model_final.pt, checkpoint.rle, tensorboard/
//     run.lock               the one writer's lock (io/run_lock.hpp)
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <tuple>
#include <utility>
#include <vector>

#include "io/table.hpp"

namespace rle::engine {

// The paths of one run's files.
class RunFiles {
 public:
  explicit RunFiles(std::filesystem::path dir) : dir_(std::move(dir)) {}
  const std::filesystem::path& dir() const { return dir_; }
  std::filesystem::path config() const { return dir_ / "config.toml"; }
  std::filesystem::path episodes() const { return dir_ / "episodes.csv"; }
  std::filesystem::path updates() const { return dir_ / "updates.csv"; }
  std::filesystem::path evaluations() const { return dir_ / kEvaluations; }
  std::filesystem::path final_eval() const { return dir_ / "eval.csv"; }
  std::filesystem::path eval(std::string_view model) const { return dir_ / ("eval_" + std::string(model) + ".csv"); }
  std::filesystem::path trace(std::string_view model) const {
    return dir_ / ("eval_" + std::string(model) + "_trace.csv");
  }
  std::filesystem::path summary() const { return dir_ / kSummary; }
  std::filesystem::path model(std::string_view name) const { return dir_ / model_file(name); }
  std::filesystem::path checkpoint() const { return dir_ / "checkpoint.rle"; }
  std::filesystem::path lock() const { return dir_ / "run.lock"; }  // io/run_lock.hpp
  std::filesystem::path tensorboard() const { return dir_ / "tensorboard"; }

  static constexpr const char* kEvaluations = "evals.csv";
  static constexpr const char* kSummary = "summary.json";
  // model_NAME.pt: "best" (the paper's rule, or agent.best_model), "final", or an imported name.
  static std::string model_file(std::string_view name) { return "model_" + std::string(name) + ".pt"; }
  // A finished run: it has its summary.
  bool finished() const { return std::filesystem::exists(summary()); }

 private:
  std::filesystem::path dir_;
};

// episodes.csv: one training episode; `step` is the environment steps taken when it ended.
struct EpisodeRow {
  std::int64_t episode = 0, step = 0;
  double episode_return = 0;
  std::int64_t length = 0;
  bool terminated = false, truncated = false;
  static constexpr auto columns() {
    return std::tuple{column("episode", &EpisodeRow::episode),       column("step", &EpisodeRow::step),
                      column("return", &EpisodeRow::episode_return), column("length", &EpisodeRow::length),
                      column("terminated", &EpisodeRow::terminated), column("truncated", &EpisodeRow::truncated)};
  }
};

// updates.csv: one gradient step: its TD loss, the batch's mean predicted Q(s, a), and the
// explorer's schedule value, in a column named by the explorer ("epsilon", "temperature").
struct UpdateRow {
  std::int64_t update = 0, step = 0;
  double loss = 0, q_mean = 0, explore_value = 0;
  static constexpr auto columns() {
    return std::tuple{column("update", &UpdateRow::update), column("step", &UpdateRow::step),
                      column("loss", &UpdateRow::loss), column("q_mean", &UpdateRow::q_mean),
                      column("", &UpdateRow::explore_value)};
  }
};

// evals.csv: one greedy evaluation during training (eval_freq_episodes episodes).
struct EvaluationRow {
  std::int64_t evaluation = 0, step = 0;
  double mean_return = 0, std_return = 0, mean_length = 0;
  static constexpr auto columns() {
    return std::tuple{column("evaluation", &EvaluationRow::evaluation), column("step", &EvaluationRow::step),
                      column("mean_return", &EvaluationRow::mean_return),
                      column("std_return", &EvaluationRow::std_return),
                      column("mean_length", &EvaluationRow::mean_length)};
  }
};

// eval.csv and eval_MODEL.csv: one greedy episode.
struct EvalEpisodeRow {
  std::int64_t episode = 0;
  double episode_return = 0;
  std::int64_t length = 0;
  static constexpr auto columns() {
    return std::tuple{column("episode", &EvalEpisodeRow::episode), column("return", &EvalEpisodeRow::episode_return),
                      column("length", &EvalEpisodeRow::length)};
  }
};

// eval_MODEL_trace.csv: one step t (from 1) of a greedy episode: max_a Q(s_{t-1}, a) and its reward.
struct TraceRow {
  std::int64_t episode = 0, t = 0;
  float max_q = 0;
  double reward = 0;
  static constexpr auto columns() {
    return std::tuple{column("episode", &TraceRow::episode), column("t", &TraceRow::t),
                      column("max_q", &TraceRow::max_q), column("reward", &TraceRow::reward)};
  }
};

// The paper's own logs (ENV_NET_episodes.csv, from its TensorBoard files): one training episode
// of one seed. Their scores are float32 values.
struct PaperEpisodeRow {
  std::int64_t seed = 0, episode = 0;
  float score = 0;
  std::int64_t length = 0;
  static constexpr auto columns() {
    return std::tuple{column("seed", &PaperEpisodeRow::seed), column("episode", &PaperEpisodeRow::episode),
                      column("score", &PaperEpisodeRow::score), column("length", &PaperEpisodeRow::length)};
  }
};

// targets.csv beside the paper's logs: the target score tau of each environment in the paper's
// statistics (engine report).
inline constexpr const char* kPaperTargets = "targets.csv";
struct PaperTargetRow {
  std::string env;
  double tau = 0;
  static constexpr auto columns() {
    return std::tuple{column("env", &PaperTargetRow::env), column("tau", &PaperTargetRow::tau)};
  }
};

// table2.csv beside them: the paper's Table 2, one environment and network a row.
inline constexpr const char* kPaperTable = "table2.csv";
struct PaperTableRow {
  std::string env, experiment;  // the network, as the paper's configs are labelled
  double mean = 0, best = 0;
  static constexpr auto columns() {
    return std::tuple{column("env", &PaperTableRow::env), column("experiment", &PaperTableRow::experiment),
                      column("mean", &PaperTableRow::mean), column("best", &PaperTableRow::best)};
  }
};

// summary.json. Numbers that are not finite are written as null and read back as NaN.
struct Summary {
  struct Plugin {
    std::string name, version, plugin, plugin_version, file, sha256;
  };
  struct BestModel {
    std::string file = RunFiles::model_file("best"), rule;
    std::int64_t step = 0;
    std::optional<std::int64_t> episode;     // rule "train_episode": the episode that saved it
    std::optional<double> episode_return;    // and its return
    std::optional<double> eval_mean_return;  // rule "eval": the evaluation's mean return
  };
  struct Evaluations {  // during training, with experiment.eval_freq
    std::string file = RunFiles::kEvaluations;
    std::int64_t count = 0;
    double best_mean_return = 0;
  };
  struct FinalEval {
    std::string model = RunFiles::model_file("final");
    std::int64_t episodes = 0;
    std::uint64_t seed = 0;
    double mean_return = 0;
  };
  struct Versions {
    std::string rle, torch, fingerprint, blas;
    std::int64_t abi = 0;
  };
  struct Timing {  // what depends on the machine and the clock
    double wall_time_s = 0, steps_per_second = 0;
    std::int64_t segments = 1, threads = 1;
    std::string host, finished_at;
    std::vector<std::pair<std::string, double>> profile_s;  // the training loop's time by phase
  };

  std::string experiment;
  std::optional<std::string> label;  // absent in runs of engines before labels
  std::uint64_t seed = 0;
  std::string env;  // the environment's id, "Acrobot-v1"
  std::int64_t total_timesteps = 0, episodes = 0, updates = 0, skipped_updates = 0, parameter_count = 0;
  double mean_return = 0, last_return = 0, best_return = 0, reward_threshold = 0;
  // The return that normalises to 1 in engine report (EnvSpec::score_target, else the reward
  // threshold; NaN: neither); absent in runs of engines before it.
  std::optional<double> score_target;
  BestModel best_model;
  std::optional<Evaluations> evaluations;
  FinalEval eval;
  std::vector<std::pair<std::string, std::string>> models;  // each model file the run wrote, and its SHA-256
  Versions versions;
  std::vector<std::pair<std::string, Plugin>> plugins;  // by role: env, network, replay, explorer
  Timing timing;

  // The experiment the run belongs to: its label, else (older runs) its name.
  const std::string& experiment_label() const { return label ? *label : experiment; }
  const Plugin& plugin(std::string_view role) const;
};

std::string summary_json(const Summary& summary);
// BadInput naming the file if it is not a run summary.
Summary read_summary(const std::filesystem::path& path);

}  // namespace rle::engine
