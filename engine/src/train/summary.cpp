#include "train/summary.hpp"

#include <unistd.h>

#include <torch/version.h>

#include <chrono>
#include <cmath>

#include <fmt/chrono.h>
#include <fmt/format.h>

#include "io/files.hpp"
#include "io/run_files.hpp"
#include "io/sha256.hpp"
#include "rle/environment.hpp"
#include "runtime/blas.hpp"
#include "setup/config.hpp"

namespace fs = std::filesystem;

namespace rle::engine {
namespace {

// The versions and every plugin's name, version, file and SHA-256.
void provenance(Summary& s, const Plan& plan) {
  s.versions = {RLE_SDK_VERSION, TORCH_VERSION, RLE_BUILD_FINGERPRINT, blas_description(), RLE_ABI_VERSION};
  const std::pair<const char*, const Role*> roles[] = {
      {"env", &plan.env}, {"network", &plan.network}, {"replay", &plan.replay}, {"explorer", &plan.explorer}};
  for (const auto& [name, role] : roles) {
    const Component& c = *role->component;
    s.plugins.emplace_back(name,
                           Summary::Plugin{c.name, c.version, c.plugin, c.plugin_version,
                                           fs::absolute(c.file).lexically_normal().string(), sha256_file(c.file)});
  }
}

Summary::Timing timing(const RunSummary& run, std::int64_t total_timesteps) {
  const Counters& c = run.counters;
  char host[256] = {};
  ::gethostname(host, sizeof host - 1);
  Summary::Timing t{c.train_seconds, total_timesteps / c.train_seconds, c.segments, run.threads, host, {}, {}};
  for (int phase = 0; phase < Profile::kPhases; ++phase)
    t.profile_s.emplace_back(Profile::kNames[static_cast<std::size_t>(phase)], run.profile.seconds(phase));
  const auto now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  t.finished_at = fmt::format("{:%Y-%m-%dT%H:%M:%SZ}", fmt::gmtime(now));
  return t;
}

}  // namespace

double eval_mean(const std::vector<EvalEpisode>& eval) {
  double sum = 0;
  for (const auto& e : eval) sum += e.episode_return;
  return eval.empty() ? std::nan("") : sum / eval.size();
}

void write_summary(const fs::path& file, const RunSummary& run) {
  const Plan& plan = run.plan;
  const Counters& c = run.counters;
  const ExperimentConfig experiment = plan.experiment_config();
  const AgentConfig agent = plan.agent_config();
  Summary s;
  s.experiment = plan.name();
  s.label = plan.label();
  s.seed = plan.seed();
  s.env = run.spec.id;
  s.total_timesteps = experiment.total_timesteps;
  s.episodes = c.episode;
  s.updates = c.update;
  s.skipped_updates = c.skipped_updates;
  s.parameter_count = run.parameter_count;
  s.mean_return = c.episode ? c.return_sum / c.episode : std::nan("");
  s.last_return = c.last_return;
  s.best_return = c.best_return;
  s.reward_threshold = run.spec.reward_threshold.value_or(std::nan(""));
  s.score_target = run.spec.score_target ? *run.spec.score_target : s.reward_threshold;
  s.best_model.rule = agent.best_model;
  if (agent.best_by_eval()) {
    s.best_model.step = c.best_eval_step;
    s.best_model.eval_mean_return = c.best_eval;
  } else {
    s.best_model.step = c.best_step;
    s.best_model.episode = c.best_episode;
    s.best_model.episode_return = c.best_return;
  }
  if (experiment.eval_freq > 0)
    s.evaluations = Summary::Evaluations{.count = c.evaluations, .best_mean_return = c.best_eval};
  s.eval = {.episodes = static_cast<std::int64_t>(run.eval.size()),
            .seed = run.eval_seed,
            .mean_return = eval_mean(run.eval)};
  if (!c.best_model_sha256.empty()) s.models.emplace_back(RunFiles::model_file("best"), c.best_model_sha256);
  s.models.emplace_back(RunFiles::model_file("final"), run.final_model_sha256);
  provenance(s, plan);
  s.timing = timing(run, experiment.total_timesteps);
  write_file_atomic(file, summary_json(s));
}

}  // namespace rle::engine
