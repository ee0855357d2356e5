#include "train/summary.hpp"

#include <unistd.h>

#include <torch/version.h>

#include <chrono>
#include <cmath>

#include <fmt/chrono.h>
#include <fmt/format.h>

#include "io/files.hpp"
#include "io/json.hpp"
#include "io/sha256.hpp"
#include "rle/environment.hpp"
#include "runtime/blas.hpp"
#include "setup/config.hpp"

namespace fs = std::filesystem;

namespace rle::engine {
namespace {

void write_provenance(JsonWriter& json, const Plan& plan) {
  json.begin_object("versions")
      .field("rle", RLE_SDK_VERSION)
      .field("abi", std::int64_t{RLE_ABI_VERSION})
      .field("torch", TORCH_VERSION)
      .field("fingerprint", RLE_BUILD_FINGERPRINT)
      .field("blas", blas_description())
      .end_object();
  json.begin_object("plugins");
  const std::pair<const char*, const Role*> roles[] = {
      {"env", &plan.env}, {"network", &plan.network}, {"replay", &plan.replay}, {"explorer", &plan.explorer}};
  for (const auto& [name, role] : roles) {
    const Component& c = *role->component;
    json.begin_object(name)
        .field("name", c.name)
        .field("version", c.version)
        .field("plugin", c.plugin)
        .field("plugin_version", c.plugin_version)
        .field("file", fs::absolute(c.file).lexically_normal().string())
        .field("sha256", sha256_file(c.file))
        .end_object();
  }
  json.end_object();
}

void write_timing(JsonWriter& json, const RunSummary& run, std::int64_t total_timesteps) {
  const Counters& c = run.counters;
  char host[256] = {};
  ::gethostname(host, sizeof host - 1);
  json.begin_object("timing")
      .field("wall_time_s", c.train_seconds)
      .field("steps_per_second", total_timesteps / c.train_seconds)
      .field("segments", c.segments)
      .field("threads", std::int64_t{run.threads})
      .field("host", std::string(host));
  json.begin_object("profile_s");
  for (int phase = 0; phase < Profile::kPhases; ++phase)
    json.field(Profile::kNames[static_cast<std::size_t>(phase)], run.profile.seconds(phase));
  const auto now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  json.end_object().field("finished_at", fmt::format("{:%Y-%m-%dT%H:%M:%SZ}", fmt::gmtime(now))).end_object();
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
  const std::int64_t total_timesteps = plan.experiment_config().total_timesteps;
  JsonWriter json;
  json.begin_object()
      .field("experiment", plan.name())
      .field("label", plan.label())
      .field("seed", static_cast<std::int64_t>(plan.seed()))
      .field("env", run.spec.id)
      .field("total_timesteps", total_timesteps)
      .field("episodes", c.episode)
      .field("updates", c.update)
      .field("skipped_updates", c.skipped_updates)
      .field("parameter_count", run.parameter_count);
  json.begin_object("returns")
      .field("mean", c.episode ? c.return_sum / c.episode : std::nan(""))
      .field("last", c.last_return)
      .field("best", c.best_return)
      .field("reward_threshold", run.spec.reward_threshold.value_or(std::nan("")))
      .end_object();
  const AgentConfig agent = plan.agent_config();
  json.begin_object("best_model").field("file", "model_best.pt").field("rule", agent.best_model);
  if (agent.best_by_eval()) json.field("step", c.best_eval_step).field("eval_mean_return", c.best_eval);
  else json.field("episode", c.best_episode).field("step", c.best_step).field("return", c.best_return);
  json.end_object();
  if (plan.experiment_config().eval_freq > 0)
    json.begin_object("evaluations")
        .field("file", "evals.csv")
        .field("count", c.evaluations)
        .field("best_mean_return", c.best_eval)
        .end_object();
  json.begin_object("eval")
      .field("model", "model_final.pt")
      .field("episodes", static_cast<std::int64_t>(run.eval.size()))
      .field("seed", static_cast<std::int64_t>(run.eval_seed))
      .field("mean_return", eval_mean(run.eval))
      .end_object();
  write_provenance(json, plan);
  write_timing(json, run, total_timesteps);
  json.end_object();
  write_file_atomic(file, json.str());
}

}  // namespace rle::engine
