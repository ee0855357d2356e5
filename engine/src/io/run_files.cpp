#include "io/run_files.hpp"

#include <cmath>
#include <limits>

#include <nlohmann/json.hpp>

#include "errors.hpp"
#include "io/files.hpp"
#include "io/json.hpp"

namespace rle::engine {

const Summary::Plugin& Summary::plugin(std::string_view role) const {
  for (const auto& [name, p] : plugins)
    if (name == role) return p;
  throw BadInput("summary of " + experiment + ": no " + std::string(role) + " plugin");
}

// The writer and the reader below name the same keys in the same order: the one definition of
// summary.json's layout.
std::string summary_json(const Summary& s) {
  JsonWriter json;
  json.begin_object()
      .field("experiment", s.experiment)
      .field("label", s.experiment_label())
      .field("seed", static_cast<std::int64_t>(s.seed))
      .field("env", s.env)
      .field("total_timesteps", s.total_timesteps)
      .field("episodes", s.episodes)
      .field("updates", s.updates)
      .field("skipped_updates", s.skipped_updates)
      .field("parameter_count", s.parameter_count);
  json.begin_object("returns")
      .field("mean", s.mean_return)
      .field("last", s.last_return)
      .field("best", s.best_return)
      .field("reward_threshold", s.reward_threshold);
  if (s.score_target) json.field("score_target", *s.score_target);
  json.end_object();
  const auto& b = s.best_model;
  json.begin_object("best_model").field("file", b.file).field("rule", b.rule);
  if (b.eval_mean_return) json.field("step", b.step).field("eval_mean_return", *b.eval_mean_return);
  else
    json.field("episode", b.episode.value_or(-1)).field("step", b.step).field("return", b.episode_return.value_or(0));
  json.end_object();
  if (const auto& e = s.evaluations)
    json.begin_object("evaluations")
        .field("file", e->file)
        .field("count", e->count)
        .field("best_mean_return", e->best_mean_return)
        .end_object();
  json.begin_object("eval")
      .field("model", s.eval.model)
      .field("episodes", s.eval.episodes)
      .field("seed", static_cast<std::int64_t>(s.eval.seed))
      .field("mean_return", s.eval.mean_return)
      .end_object();
  json.begin_object("models");
  for (const auto& [file, sha256] : s.models) json.field(file, sha256);
  json.end_object();
  const auto& v = s.versions;
  json.begin_object("versions")
      .field("rle", v.rle)
      .field("abi", v.abi)
      .field("torch", v.torch)
      .field("fingerprint", v.fingerprint)
      .field("blas", v.blas)
      .end_object();
  json.begin_object("plugins");
  for (const auto& [role, p] : s.plugins)
    json.begin_object(role)
        .field("name", p.name)
        .field("version", p.version)
        .field("plugin", p.plugin)
        .field("plugin_version", p.plugin_version)
        .field("file", p.file)
        .field("sha256", p.sha256)
        .end_object();
  json.end_object();
  const auto& t = s.timing;
  json.begin_object("timing")
      .field("wall_time_s", t.wall_time_s)
      .field("steps_per_second", t.steps_per_second)
      .field("segments", t.segments)
      .field("threads", t.threads)
      .field("host", t.host);
  json.begin_object("profile_s");
  for (const auto& [phase, seconds] : t.profile_s) json.field(phase, seconds);
  json.end_object().field("finished_at", t.finished_at).end_object();
  json.end_object();
  return json.str();
}

namespace {

// A number written by JsonWriter: null where it was not finite.
double number(const Json& j) { return j.is_null() ? std::numeric_limits<double>::quiet_NaN() : j.get<double>(); }

}  // namespace

Summary read_summary(const std::filesystem::path& path) {
  const std::string source = path.string();
  const Json j = parse_json(read_file(path), source);
  Summary s;
  read_json(source, [&] {
    s.experiment = j.at("experiment").get<std::string>();
    if (j.contains("label")) s.label = j.at("label").get<std::string>();
    s.seed = unsigned_integer(j.at("seed"));
    s.env = j.at("env").get<std::string>();
    s.total_timesteps = integer(j.at("total_timesteps"));
    s.episodes = integer(j.at("episodes"));
    s.updates = integer(j.at("updates"));
    s.skipped_updates = j.contains("skipped_updates") ? integer(j.at("skipped_updates")) : 0;
    s.parameter_count = integer(j.at("parameter_count"));
    const Json& r = j.at("returns");
    s.mean_return = number(r.at("mean"));
    s.last_return = number(r.at("last"));
    s.best_return = number(r.at("best"));
    s.reward_threshold = number(r.at("reward_threshold"));
    if (r.contains("score_target")) s.score_target = number(r.at("score_target"));
    const Json& b = j.at("best_model");
    s.best_model.file = b.at("file").get<std::string>();
    s.best_model.rule = b.at("rule").get<std::string>();
    s.best_model.step = integer(b.at("step"));
    if (b.contains("eval_mean_return")) s.best_model.eval_mean_return = number(b.at("eval_mean_return"));
    if (b.contains("episode")) s.best_model.episode = integer(b.at("episode"));
    if (b.contains("return")) s.best_model.episode_return = number(b.at("return"));
    if (j.contains("evaluations")) {
      const Json& e = j.at("evaluations");
      s.evaluations = Summary::Evaluations{e.at("file").get<std::string>(), integer(e.at("count")),
                                           number(e.at("best_mean_return"))};
    }
    const Json& e = j.at("eval");
    s.eval = {e.at("model").get<std::string>(), integer(e.at("episodes")), unsigned_integer(e.at("seed")),
              number(e.at("mean_return"))};
    if (j.contains("models"))  // runs of engines before model digests have none
      for (const auto& [file, sha256] : j.at("models").items()) s.models.emplace_back(file, sha256.get<std::string>());
    const Json& v = j.at("versions");
    s.versions = {v.at("rle").get<std::string>(), v.at("torch").get<std::string>(),
                  v.at("fingerprint").get<std::string>(), v.at("blas").get<std::string>(), integer(v.at("abi"))};
    for (const auto& [role, p] : j.at("plugins").items())
      s.plugins.emplace_back(
          role, Summary::Plugin{p.at("name").get<std::string>(), p.at("version").get<std::string>(),
                                p.at("plugin").get<std::string>(), p.at("plugin_version").get<std::string>(),
                                p.at("file").get<std::string>(), p.at("sha256").get<std::string>()});
    const Json& t = j.at("timing");
    s.timing.wall_time_s = number(t.at("wall_time_s"));
    s.timing.steps_per_second = number(t.at("steps_per_second"));
    s.timing.segments = integer(t.at("segments"));
    s.timing.threads = integer(t.at("threads"));
    s.timing.host = t.at("host").get<std::string>();
    s.timing.finished_at = t.at("finished_at").get<std::string>();
    for (const auto& [phase, seconds] : t.at("profile_s").items())
      s.timing.profile_s.emplace_back(phase, number(seconds));
  });
  return s;
}

}  // namespace rle::engine
