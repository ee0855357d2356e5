#include "experiments/report.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <set>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "errors.hpp"
#include "experiments/run_eval.hpp"
#include "experiments/stats.hpp"
#include "io/files.hpp"
#include "io/json.hpp"
#include "io/progress.hpp"
#include "io/run_files.hpp"

namespace fs = std::filesystem;

namespace rle::engine {
namespace {

using stats::IntervalEstimate;
using stats::Metric;
using stats::ScoreMatrix;

constexpr Metric kMetrics[] = {Metric::median, Metric::iqm, Metric::mean, Metric::optimality_gap};
constexpr const char* kMetricNames[] = {"median", "iqm", "mean", "optimality_gap"};

// One seed of one experiment on one environment.
struct RunData {
  std::vector<double> episode_returns;                  // training episodes, in order
  std::vector<std::pair<double, double>> step_returns;  // (fraction of training at the episode's end, return)
  std::vector<std::pair<double, double>> eval_returns;  // (fraction of training, mean greedy return): evals.csv
  std::optional<double> score;                          // standard protocol: mean greedy return
};

using Key = std::pair<std::string, std::string>;          // environment, experiment
using Targets = std::map<std::string, std::set<double>>;  // environment -> the target scores its data names

double mean_of(const std::vector<double>& v) { return std::accumulate(v.begin(), v.end(), 0.0) / v.size(); }

void load_run(const RunFiles& files, const ReportOptions& options, std::map<Key, std::vector<RunData>>& data,
              Targets& targets) {
  const Summary summary = read_summary(files.summary());
  // A run's target score: its environment's (summary.json), or an older engine's run's reward threshold.
  if (const double target = summary.score_target.value_or(summary.reward_threshold); std::isfinite(target))
    targets[summary.env].insert(target);
  const double total = static_cast<double>(summary.total_timesteps);
  RunData run;
  for (const auto& e : read_rows<EpisodeRow>(files.episodes())) {
    run.episode_returns.push_back(e.episode_return);
    run.step_returns.emplace_back(e.step / total, e.episode_return);
  }
  if (fs::exists(files.evaluations()))
    for (const auto& e : read_rows<EvaluationRow>(files.evaluations()))
      run.eval_returns.emplace_back(e.step / total, e.mean_return);
  std::vector<double> eval;
  if (options.score == "best") {
    for (const auto& e : evaluate_run(files.dir(), "best", 20, std::nullopt, options.plugin_paths).episodes)
      eval.push_back(e.episode_return);
  } else if (fs::exists(files.final_eval())) {
    for (const auto& e : read_rows<EvalEpisodeRow>(files.final_eval())) eval.push_back(e.episode_return);
  }
  if (!eval.empty()) run.score = mean_of(eval);
  data[{summary.env, summary.experiment_label()}].push_back(std::move(run));
}

// The paper's logs: ENV_NET_episodes.csv (io/run_files.hpp's PaperEpisodeRow), with the paper's
// target scores in targets.csv beside them, if it is there.
void load_paper_logs(const fs::path& file, std::map<Key, std::vector<RunData>>& data, Targets& targets) {
  const std::string stem = file.filename().string();
  const auto first = stem.find('_'), second = stem.find('_', first + 1);
  const Key key{stem.substr(0, first), stem.substr(first + 1, second - first - 1)};
  if (const fs::path paper = file.parent_path() / kPaperTargets; fs::exists(paper))
    for (const auto& row : read_rows<PaperTargetRow>(paper))
      if (row.env == key.first) targets[row.env].insert(row.tau);
  std::map<std::int64_t, RunData> seeds;
  for (const auto& row : read_rows<PaperEpisodeRow>(file)) seeds[row.seed].episode_returns.push_back(row.score);
  for (auto& [seed, run] : seeds) data[key].push_back(std::move(run));
}

struct Writer {
  std::string aggregates = "protocol,env,algorithm,metric,point,lower,upper\n";
  std::string improvement = "protocol,env,x,y,point,lower,upper\n";
  std::string efficiency = "protocol,env,algorithm,point,fraction,iqm,lower,upper,returns\n";
  std::string profiles = "protocol,env,algorithm,tau,fraction,lower,upper\n";
  std::string curves = "env,algorithm,episode,mean_score,rolling_mean\n";
  JsonWriter json;
  std::size_t label_width = 10;  // of the printed experiment column, at least "EXPERIMENT"
  std::FILE* out = stdout;       // the printed tables
};

std::string ci(const IntervalEstimate& e) { return fmt::format("{:.4f} [{:.4f}, {:.4f}]", e.point, e.lower, e.upper); }

void print_aggregates(const std::string& protocol, const std::string& env, const std::string& algorithm,
                      const std::vector<IntervalEstimate>& estimates, Writer& w, const std::string& extra) {
  std::fprintf(w.out, "  %-16s %-*s %-34s %-34s %-34s %-34s %s\n", env.c_str(), static_cast<int>(w.label_width),
               algorithm.c_str(), ci(estimates[0]).c_str(), ci(estimates[1]).c_str(), ci(estimates[2]).c_str(),
               ci(estimates[3]).c_str(), extra.c_str());
  w.json.begin_object().field("env", env).field("algorithm", algorithm);
  for (std::size_t m = 0; m < estimates.size(); ++m) {
    w.aggregates += fmt::format("{},{},{},{},{},{},{}\n", protocol, env, algorithm, kMetricNames[m], estimates[m].point,
                                estimates[m].lower, estimates[m].upper);
    w.json.begin_object(kMetricNames[m])
        .field("point", estimates[m].point)
        .field("lower", estimates[m].lower)
        .field("upper", estimates[m].upper)
        .end_object();
  }
}

void write_profile(const std::string& protocol, const std::string& env, const std::string& algorithm,
                   const ScoreMatrix& scores, const stats::BootstrapOptions& boot, Writer& w) {
  std::vector<double> taus;
  for (int i = 0; i <= 20; ++i) taus.push_back(i / 20.0);
  const auto profile = stats::performance_profile(scores, taus, boot);
  for (std::size_t i = 0; i < taus.size(); ++i)
    w.profiles += fmt::format("{},{},{},{},{},{},{}\n", protocol, env, algorithm, taus[i], profile[i].point,
                              profile[i].lower, profile[i].upper);
}

// One P(X > Y): its printed line, its CSV row and its report.json entry.
void write_improvement(const std::string& protocol, const std::string& env, const std::string& x, const std::string& y,
                       const IntervalEstimate& e, Writer& w) {
  std::fprintf(w.out, "  %-16s P(%s > %s) = %s\n", env.c_str(), x.c_str(), y.c_str(), ci(e).c_str());
  w.improvement += fmt::format("{},{},{},{},{},{},{}\n", protocol, env, x, y, e.point, e.lower, e.upper);
  w.json.begin_object().field("env", env);
  w.json.field("x", x).field("y", y).field("point", e.point).field("lower", e.lower).field("upper", e.upper);
  w.json.end_object();
}

std::string header(const Writer& w) {
  return fmt::format("  {:<16} {:<{}} {:<34} {:<34} {:<34} {:<34}", "ENV", "EXPERIMENT", w.label_width,
                     "median [95% CI]", "IQM", "mean", "optimality gap");
}

// Whether P(x > y) is asked for: every pair, the pairs given, or the pairs of --compare's experiments.
bool compared(const ReportOptions& options, const std::string& x, const std::string& y) {
  if (x == y) return false;
  if (!options.pairs.empty())
    return std::find(options.pairs.begin(), options.pairs.end(), std::pair{x, y}) != options.pairs.end();
  if (options.compare.empty()) return true;
  auto listed = [&](const std::string& a) {
    return std::find(options.compare.begin(), options.compare.end(), a) != options.compare.end();
  };
  return listed(x) && listed(y);
}

// Bootstrap options of one statistic: --reps (at most `max_reps`), --seed, --jobs threads, and a
// progress line naming `what` while it takes longer than a few seconds.
stats::BootstrapOptions bootstrap(const ReportOptions& options, const std::string& what,
                                  std::size_t max_reps = std::numeric_limits<std::size_t>::max()) {
  stats::BootstrapOptions b{std::min(options.reps, max_reps), 0.95, options.seed, options.jobs};
  b.progress = [what, line = std::shared_ptr<Progress>(), last = std::size_t{0}](std::size_t done,
                                                                                 std::size_t reps) mutable {
    if (!line || done < last) line = std::make_shared<Progress>("report: " + what, reps, 10.0, "replication", 1);
    last = done;
    if (done == reps) line->finish();
    else if (line->due()) line->show(static_cast<std::int64_t>(done));
  };
  return b;
}

void paper_protocol(const std::map<Key, std::vector<RunData>>& data, const ReportOptions& options, Writer& w) {
  std::fprintf(w.out,
               "Protocol: paper (each seed's training scores resampled to the network's longest episode count, "
               "normalised by that network's own minimum; rliable's runs = episodes, tasks = seeds)\n%s\n",
               header(w).c_str());
  w.json.begin_array("paper");
  std::map<std::string, std::map<std::string, ScoreMatrix>> by_env;
  for (const auto& [key, runs] : data) {
    const auto& [env, algorithm] = key;
    const double tau = options.tau.at(env);
    std::vector<std::vector<double>> seeds;
    for (const auto& r : runs)
      if (!r.episode_returns.empty()) seeds.push_back(r.episode_returns);
    if (seeds.empty()) continue;
    const auto network = stats::paper::network_scores(seeds, tau);
    const std::string what = fmt::format("paper {} {}", env, algorithm);
    const auto estimates = stats::interval_estimates(network.scores, kMetrics, bootstrap(options, what));
    print_aggregates("paper", env, algorithm, estimates, w,
                     fmt::format("min {} tau {} max_len {} seeds {}", network.min, tau, network.max_len, seeds.size()));
    w.json.field("min", network.min).field("tau", tau).field("max_len", static_cast<std::int64_t>(network.max_len));
    w.json.field("seeds", static_cast<std::int64_t>(seeds.size())).end_object();
    by_env[env][algorithm] = network.scores;

    const auto points = stats::paper::sample_efficiency_points(seeds, tau, 11);
    const auto curve = stats::sample_efficiency_curve(points, bootstrap(options, what + " sample efficiency"));
    for (std::size_t i = 0; i < curve.size(); ++i)
      w.efficiency += fmt::format("paper,{},{},{},{},{},{},{},training\n", env, algorithm, i, i / 10.0, curve[i].point,
                                  curve[i].lower, curve[i].upper);
    write_profile("paper", env, algorithm, network.scores, bootstrap(options, what + " profile", 2000), w);

    // The paper's score-vs-episode curve: the mean over seeds of the resampled sequences, with a
    // rolling average over max_len / 10 episodes.
    std::vector<double> mean(network.max_len, 0.0);
    for (const auto& s : seeds) {
      const auto up = stats::paper::upsample(s, network.max_len);
      for (std::size_t i = 0; i < up.size(); ++i) mean[i] += up[i] / seeds.size();
    }
    const std::size_t window = std::max<std::size_t>(1, network.max_len / 10);
    double rolling = 0;
    for (std::size_t i = 0; i < mean.size(); ++i) {
      rolling += mean[i] - (i >= window ? mean[i - window] : 0.0);
      w.curves += fmt::format("{},{},{},{},{}\n", env, algorithm, i, mean[i], rolling / std::min(i + 1, window));
    }
  }
  w.json.end_array();
  w.json.begin_array("paper_probability_of_improvement");
  for (const auto& [env, algorithms] : by_env)
    for (const auto& [x, sx] : algorithms)
      for (const auto& [y, sy] : algorithms)
        if (compared(options, x, y))
          write_improvement("paper", env, x, y,
                            stats::probability_of_improvement_interval(
                                sx, sy, bootstrap(options, fmt::format("paper {} P({} > {})", env, x, y))),
                            w);
  w.json.end_array();
}

// One scope of the standard protocol: an environment alone, or "all" of them as tasks.
struct Scope {
  std::string name;               // the environment, or "all"
  std::vector<std::string> envs;  // its tasks
};

// The standard protocol's inputs: per experiment and environment the run scores and runs, and per
// environment the normalisation minimum shared by every experiment's run scores.
struct StandardData {
  std::map<std::string, std::map<std::string, std::vector<double>>> scores;  // experiment -> env -> run scores
  std::map<std::string, std::map<std::string, const std::vector<RunData>*>> runs;
  std::map<std::string, double> env_min;

  explicit StandardData(const std::map<Key, std::vector<RunData>>& data) {
    for (const auto& [key, runs_of_key] : data)
      for (const auto& r : runs_of_key)
        if (r.score) {
          const auto& [env, experiment] = key;
          scores[experiment][env].push_back(*r.score);
          env_min[env] = std::min(env_min.count(env) ? env_min[env] : *r.score, *r.score);
          runs[experiment][env] = &runs_of_key;
        }
  }
  bool ran_on(const std::string& experiment, const Scope& scope) const {
    const auto& per_env = scores.at(experiment);
    return std::all_of(scope.envs.begin(), scope.envs.end(), [&](const std::string& e) { return per_env.count(e); });
  }
};

// Each environment alone, and all of them together when there are several; a warning names every
// experiment that "all" leaves out.
std::vector<Scope> standard_scopes(const StandardData& d) {
  std::vector<Scope> scopes;
  std::vector<std::string> all;
  for (const auto& [env, m] : d.env_min) scopes.push_back({env, {env}}), all.push_back(env);
  if (all.size() < 2) return scopes;
  scopes.push_back({"all", all});
  for (const auto& [experiment, per_env] : d.scores)
    if (!d.ran_on(experiment, scopes.back())) {
      std::string ran;
      for (const auto& [env, v] : per_env) ran += (ran.empty() ? "" : ", ") + env;
      std::fprintf(stderr,
                   "engine report: warning: the standard protocol over all environments leaves out '%s', "
                   "run on %s only (it is reported per environment)\n",
                   experiment.c_str(), ran.c_str());
    }
  return scopes;
}

// Sample efficiency: at 10%, 20%, ..., 100% of training, each run's mean return over the preceding
// tenth, normalised as the scores: of its greedy evaluations during training if every run of the
// scope has them (evals.csv), else of its training episodes (the CSV's `returns` column says which).
void write_sample_efficiency(const StandardData& d, const Scope& scope, const std::string& experiment, std::size_t n,
                             const ReportOptions& options, const stats::BootstrapOptions& boot, Writer& w) {
  bool greedy = true;
  for (const auto& env : scope.envs)
    for (std::size_t r = 0; r < n; ++r) greedy = greedy && !(*d.runs.at(experiment).at(env))[r].eval_returns.empty();
  std::vector<ScoreMatrix> points;
  for (int p = 1; p <= 10; ++p) {
    ScoreMatrix point(n, scope.envs.size());
    for (std::size_t t = 0; t < scope.envs.size(); ++t) {
      const std::string& env = scope.envs[t];
      const auto& runs = *d.runs.at(experiment).at(env);
      for (std::size_t r = 0; r < n; ++r) {
        std::vector<double> window;
        for (const auto& [fraction, ret] : greedy ? runs[r].eval_returns : runs[r].step_returns)
          if (fraction > (p - 1) / 10.0 && fraction <= p / 10.0 + 1e-12) window.push_back(ret);
        const double v = window.empty() ? d.env_min.at(env) : mean_of(window);
        point.at(r, t) = stats::normalize_score(v, d.env_min.at(env), options.tau.at(env));
      }
    }
    points.push_back(std::move(point));
  }
  const auto curve = stats::sample_efficiency_curve(points, boot);
  for (std::size_t i = 0; i < curve.size(); ++i)
    w.efficiency += fmt::format("standard,{},{},{},{},{},{},{},{}\n", scope.name, experiment, i, (i + 1) / 10.0,
                                curve[i].point, curve[i].lower, curve[i].upper, greedy ? "greedy" : "training");
}

// One experiment in one scope: its aggregates, performance profile and sample efficiency; returns
// its normalised score matrix (runs x tasks) for the probabilities of improvement.
ScoreMatrix standard_scope(const StandardData& d, const Scope& scope, const std::string& experiment,
                           const ReportOptions& options, const stats::BootstrapOptions& boot, Writer& w) {
  const auto& per_env = d.scores.at(experiment);
  std::size_t n = SIZE_MAX;
  for (const auto& env : scope.envs) n = std::min(n, per_env.at(env).size());
  ScoreMatrix m(n, scope.envs.size());
  std::string normalisation;
  for (std::size_t task = 0; task < scope.envs.size(); ++task) {
    const std::string& env = scope.envs[task];
    const double tau = options.tau.at(env), min = d.env_min.at(env);
    for (std::size_t r = 0; r < n; ++r) m.at(r, task) = stats::normalize_score(per_env.at(env)[r], min, tau);
    normalisation += fmt::format("{}{} min {} tau {}", task ? "; " : "", env, min, tau);
  }
  const auto estimates = stats::interval_estimates(m, kMetrics, boot);
  print_aggregates("standard", scope.name, experiment, estimates, w, fmt::format("runs {}; {}", n, normalisation));
  w.json.field("runs", static_cast<std::int64_t>(n)).field("normalisation", normalisation).end_object();
  write_profile("standard", scope.name, experiment, m, bootstrap(options, "standard profile", 2000), w);
  write_sample_efficiency(d, scope, experiment, n, options, boot, w);
  return m;
}

void standard_protocol(const std::map<Key, std::vector<RunData>>& data, const ReportOptions& options, Writer& w) {
  const StandardData d(data);
  if (d.scores.empty()) return;
  std::fprintf(w.out,
               "\nProtocol: standard (one score per run: mean greedy return of its %s model; runs = seeds, tasks = "
               "environments; per-environment minimum shared by all experiments)\n%s\n",
               options.score.c_str(), header(w).c_str());
  const stats::BootstrapOptions boot = bootstrap(options, "standard");
  const std::vector<Scope> scopes = standard_scopes(d);
  std::map<std::string, std::map<std::string, ScoreMatrix>> matrices;  // scope -> experiment -> scores
  w.json.begin_array("standard");
  for (const Scope& scope : scopes)
    for (const auto& [experiment, per_env] : d.scores)
      if (d.ran_on(experiment, scope))
        matrices[scope.name].emplace(experiment, standard_scope(d, scope, experiment, options, boot, w));
  w.json.end_array();
  w.json.begin_array("standard_probability_of_improvement");
  for (const Scope& scope : scopes)
    for (const auto& [x, sx] : matrices[scope.name])
      for (const auto& [y, sy] : matrices[scope.name])
        if (compared(options, x, y))
          write_improvement("standard", scope.name, x, y, stats::probability_of_improvement_interval(sx, sy, boot), w);
  w.json.end_array();
}

// --compare's experiments must be among the runs: BadInput naming the one that is not, and those that are.
void check_compare(const std::map<Key, std::vector<RunData>>& data, const ReportOptions& options) {
  std::set<std::string> known;
  for (const auto& [key, runs] : data) known.insert(key.second);
  std::vector<std::string> named = options.compare;
  for (const auto& [x, y] : options.pairs) named.insert(named.end(), {x, y});
  for (const auto& name : named)
    if (!known.count(name)) {
      std::string listed;
      for (const auto& k : known) listed += (listed.empty() ? "'" : ", '") + k + "'";
      throw BadInput("engine report --compare: no experiment '" + name + "' among the runs (they are " + listed + ")");
    }
}

}  // namespace

void report(const ReportOptions& given) {
  ReportOptions options = given;
  if (options.inputs.empty()) throw BadInput("engine report: expected at least one run, sweep or paper-log directory");
  std::map<Key, std::vector<RunData>> data;
  Targets targets;
  for (const auto& input : options.inputs) {
    if (!fs::exists(input)) throw BadInput(input.string() + ": no such file or directory");
    std::vector<fs::path> runs, logs;
    auto consider = [&](const fs::path& p) {
      if (p.filename() == RunFiles::kSummary) runs.push_back(p.parent_path());
      const auto name = p.filename().string();
      if (name.size() > 13 && name.substr(name.size() - 13) == "_episodes.csv" &&
          std::count(name.begin(), name.end(), '_') == 2)
        logs.push_back(p);
    };
    if (fs::is_directory(input)) {
      for (const auto& e : fs::recursive_directory_iterator(input)) consider(e.path());
    } else {
      consider(input);
    }
    std::sort(runs.begin(), runs.end());
    std::sort(logs.begin(), logs.end());
    for (const auto& r : runs) load_run(RunFiles(r), options, data, targets);
    for (const auto& l : logs) load_paper_logs(l, data, targets);
  }
  if (data.empty()) throw BadInput("engine report: no runs (summary.json) or paper logs (ENV_NET_episodes.csv) found");
  for (const auto& [key, runs] : data) {
    const std::string& env = key.first;
    if (options.tau.count(env)) continue;
    const auto& named = targets[env];
    if (named.empty())
      throw BadInput("engine report: no target score for " + env +
                     " (its spec has neither a score target nor a "
                     "reward threshold); give one with --tau " +
                     env + "=T");
    if (named.size() > 1)
      throw BadInput(
          fmt::format("engine report: the runs of {} name different target scores ({}); give one with "
                      "--tau {}=T",
                      env, fmt::join(named, ", "), env));
    options.tau[env] = *named.begin();
  }

  check_compare(data, options);
  Writer w;
  w.out = options.output;
  for (const auto& [key, runs] : data) w.label_width = std::max(w.label_width, key.second.size());
  w.json.begin_object()
      .field("reps", static_cast<std::int64_t>(options.reps))
      .field("seed", static_cast<std::int64_t>(options.seed));
  paper_protocol(data, options, w);
  standard_protocol(data, options, w);
  w.json.end_object();
  fs::create_directories(options.out);
  write_file_atomic(options.out / "report.json", w.json.str());
  write_file_atomic(options.out / "aggregates.csv", w.aggregates);
  write_file_atomic(options.out / "probability_of_improvement.csv", w.improvement);
  write_file_atomic(options.out / "sample_efficiency.csv", w.efficiency);
  write_file_atomic(options.out / "performance_profiles.csv", w.profiles);
  write_file_atomic(options.out / "training_curves.csv", w.curves);
  std::fprintf(w.out,
               "\nwrote %s/{report.json,aggregates.csv,probability_of_improvement.csv,sample_efficiency.csv,"
               "performance_profiles.csv,training_curves.csv}\n",
               options.out.string().c_str());
}

}  // namespace rle::engine
