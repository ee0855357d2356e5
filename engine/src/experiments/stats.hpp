// The statistics of rliable 1.0.7 (Agarwal et al. 2021, "Deep RL at the edge of the statistical
// precipice"): aggregate metrics, probability of improvement, stratified-bootstrap percentile
// confidence intervals, sample-efficiency curves and performance profiles; plus the way the paper
// rle reproduces applied them to its training logs.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <span>
#include <vector>

namespace rle::engine::stats {

// rliable's score matrix, scores[run][task] (num_runs x num_tasks). Stored task by task, because the
// stratified bootstrap resamples runs within each task.
class ScoreMatrix {
 public:
  ScoreMatrix() = default;
  ScoreMatrix(std::size_t num_runs, std::size_t num_tasks, double fill = 0.0);
  // runs[run][task]: one row per run. Throws std::invalid_argument on ragged rows.
  static ScoreMatrix from_runs(const std::vector<std::vector<double>>& runs);
  // tasks[task][run]: one column per task, i.e. the transpose of from_runs.
  static ScoreMatrix from_tasks(const std::vector<std::vector<double>>& tasks);

  std::size_t num_runs() const { return num_runs_; }
  std::size_t num_tasks() const { return num_tasks_; }
  double& at(std::size_t run, std::size_t task) { return scores_[task * num_runs_ + run]; }
  double at(std::size_t run, std::size_t task) const { return scores_[task * num_runs_ + run]; }
  std::span<const double> task_scores(std::size_t task) const { return {scores_.data() + task * num_runs_, num_runs_}; }
  std::span<const double> values() const { return scores_; }  // every score, task by task

 private:
  std::size_t num_runs_ = 0, num_tasks_ = 0;
  std::vector<double> scores_;
};

// Score normalisation: (x - min) / (tau - min), tau being the target score.
double normalize_score(double x, double min, double tau);
ScoreMatrix normalize_scores(const ScoreMatrix& scores, double min, double tau);

// rliable.metrics, on a non-empty matrix.
double aggregate_mean(const ScoreMatrix& scores);    // mean over tasks of the per-task mean over runs
double aggregate_median(const ScoreMatrix& scores);  // median over tasks of the per-task mean over runs
// Interquartile mean: scipy.stats.trim_mean(scores, 0.25, axis=None), every run and task pooled.
double aggregate_iqm(const ScoreMatrix& scores);
// gamma - mean(min(scores, gamma)): how far the scores fall short of gamma on average.
double aggregate_optimality_gap(const ScoreMatrix& scores, double gamma = 1.0);
// Mean over tasks of P(X > Y) = U / (n_x * n_y), U the Mann-Whitney statistic (ties count 1/2).
// X and Y need the same tasks; their numbers of runs may differ.
double probability_of_improvement(const ScoreMatrix& x, const ScoreMatrix& y);

enum class Metric { median, iqm, mean, optimality_gap };
double aggregate(const ScoreMatrix& scores, Metric metric, double gamma = 1.0);

// rliable.library.score_distributions: for each tau, the fraction of all scores (runs and tasks
// pooled) above tau.
std::vector<double> run_score_distribution(const ScoreMatrix& scores, std::span<const double> taus);

// numpy.percentile(values, q) with its default linear interpolation, q in [0, 100]. Reorders values.
double percentile(std::span<double> values, double q);

struct BootstrapOptions {
  std::size_t reps = 50000;  // rliable's get_interval_estimates default (its profiles use 2000)
  double confidence = 0.95;  // CI = the (1 - c) / 2 and (1 + c) / 2 quantiles of the replications
  std::uint64_t seed = 0;    // replication block b draws from rle::Generator(SeedSequence(seed, {stream, b}))
  int jobs = 1;              // threads computing the replications; the numbers do not depend on it
  // Called after each block of replications (from one thread at a time) with how many are done.
  std::function<void(std::size_t done, std::size_t reps)> progress = nullptr;
};

struct IntervalEstimate {
  double point;  // the metric on the data itself
  double lower, upper;
};

// rliable.library.get_interval_estimates with StratifiedBootstrap: every replication resamples
// num_runs runs with replacement within each task and recomputes the metric; the CI is the
// bootstrap percentile interval. All metrics are computed from the same replications.
std::vector<IntervalEstimate> interval_estimates(const ScoreMatrix& scores, std::span<const Metric> metrics,
                                                 const BootstrapOptions& options = {}, double gamma = 1.0);
IntervalEstimate interval_estimate(const ScoreMatrix& scores, Metric metric, const BootstrapOptions& options = {},
                                   double gamma = 1.0);

// Probability of improvement with X and Y resampled independently (StratifiedIndependentBootstrap).
IntervalEstimate probability_of_improvement_interval(const ScoreMatrix& x, const ScoreMatrix& y,
                                                     const BootstrapOptions& options = {});

// IQM with its CI at each point of a training curve, one score matrix per point. The points draw
// one after another from the same generator.
std::vector<IntervalEstimate> sample_efficiency_curve(std::span<const ScoreMatrix> points,
                                                      const BootstrapOptions& options = {});

// rliable.library.create_performance_profile with the default run-score distribution: one estimate
// per tau, in the order given.
std::vector<IntervalEstimate> performance_profile(const ScoreMatrix& scores, std::span<const double> taus,
                                                  const BootstrapOptions& options = {});

// How the paper's plotting code (robertoschiavone/transformer-q-network, tqn/plot.py and
// tqn/utils/) fed its training logs to rliable, for one network of one environment.
namespace paper {

// Its `upsample`: np.interp(np.linspace(0, 1, new_len), np.linspace(0, 1, len(x)), x), bit for bit.
std::vector<double> upsample(std::span<const double> x, std::size_t new_len);

struct NetworkScores {
  std::size_t max_len = 0;  // the largest per-seed episode count
  double min = 0;           // the normalisation minimum: the least resampled score
  ScoreMatrix scores;       // normalised, max_len x num_seeds: episodes are the "runs", seeds the "tasks"
};

// Each seed's training-episode scores resampled to max_len points, normalised with that network's
// own minimum and the environment's target tau, transposed.
NetworkScores network_scores(const std::vector<std::vector<double>>& seed_scores, double tau);

// The sample-efficiency figure's input: the max_len-point sequences downsampled again to
// num_points, normalised with the minimum of that downsampled data, and each point given to
// rliable as a num_seeds x 1 matrix (seeds as runs, one task).
std::vector<ScoreMatrix> sample_efficiency_points(const std::vector<std::vector<double>>& seed_scores, double tau,
                                                  std::size_t num_points = 11);

}  // namespace paper

}  // namespace rle::engine::stats
