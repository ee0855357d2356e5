#include "experiments/stats.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <mutex>
#include <numeric>
#include <stdexcept>
#include <string>
#include <thread>

#include "rle/random.hpp"

namespace rle::engine::stats {
namespace {

// rliable's IQM is trim_mean(proportiontocut=0.25).
constexpr double kIqmCut = 0.25;

void require(bool condition, const char* what) {
  if (!condition) throw std::invalid_argument(std::string("stats: ") + what);
}

void require_scores(const ScoreMatrix& scores) {
  require(scores.num_runs() > 0 && scores.num_tasks() > 0, "empty score matrix");
}

std::vector<double> task_means_of(const ScoreMatrix& scores) {
  require_scores(scores);
  std::vector<double> means;
  for (std::size_t t = 0; t < scores.num_tasks(); ++t) {
    const auto column = scores.task_scores(t);
    means.push_back(std::accumulate(column.begin(), column.end(), 0.0) / static_cast<double>(column.size()));
  }
  return means;
}

// np.median: the middle value, or the mean of the two middle values. Reorders values.
double median_of(std::span<double> values) {
  const auto middle = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), middle, values.end());
  if (values.size() % 2 == 1) return *middle;
  return (*std::max_element(values.begin(), middle) + *middle) / 2;
}

// scipy.stats.trim_mean's cut: lowercut = int(proportion * n) values off each end.
std::size_t lower_cut(std::size_t n) { return static_cast<std::size_t>(kIqmCut * static_cast<double>(n)); }

// The distinct scores of every cell in ascending order, and each cell's place among them: the
// trimmed mean of a resample is then a walk over the multiplicities of distinct values, with no
// sort per replication (training scores repeat: CartPole's 67,720 are 493 distinct values).
struct SortedPool {
  std::vector<double> sorted;
  std::vector<std::uint32_t> position;  // position[cell] in `sorted`, cells as in ScoreMatrix::values()

  explicit SortedPool(std::span<const double> values) : sorted(values.begin(), values.end()) {
    std::sort(sorted.begin(), sorted.end());
    sorted.erase(std::unique(sorted.begin(), sorted.end()), sorted.end());
    for (double v : values)
      position.push_back(
          static_cast<std::uint32_t>(std::lower_bound(sorted.begin(), sorted.end(), v) - sorted.begin()));
  }

  // The trimmed mean of a multiset that holds sorted[i] counts[i] times, `total` values in all.
  double trimmed_mean(std::span<const std::uint32_t> counts, std::size_t total) const {
    const std::size_t low = lower_cut(total), high = total - low;
    double sum = 0;
    for (std::size_t i = 0, begin = 0; i < sorted.size() && begin < high; ++i) {
      const std::size_t end = begin + counts[i];
      const std::size_t from = std::max(begin, low), to = std::min(end, high);
      if (from < to) sum += static_cast<double>(to - from) * sorted[i];
      begin = end;
    }
    return sum / static_cast<double>(high - low);
  }
};

// One task of P(X > Y): the distinct values of X's and Y's scores in ascending order and each run's
// value index, so U is a walk over multiplicities.
struct TaskComparison {
  std::vector<std::uint32_t> x_value, y_value;
  std::size_t num_values;

  TaskComparison(std::span<const double> x, std::span<const double> y) {
    std::vector<double> values(x.begin(), x.end());
    values.insert(values.end(), y.begin(), y.end());
    std::sort(values.begin(), values.end());
    values.erase(std::unique(values.begin(), values.end()), values.end());
    num_values = values.size();
    auto index = [&](double v) {
      return static_cast<std::uint32_t>(std::lower_bound(values.begin(), values.end(), v) - values.begin());
    };
    for (double v : x) x_value.push_back(index(v));
    for (double v : y) y_value.push_back(index(v));
  }

  // U / (n_x * n_y) for a resample holding distinct value v x_count[v] and y_count[v] times.
  double improvement(std::span<const std::uint32_t> x_count, std::span<const std::uint32_t> y_count) const {
    double u = 0, y_below = 0;
    for (std::size_t v = 0; v < num_values; ++v) {
      u += x_count[v] * (y_below + 0.5 * y_count[v]);
      y_below += y_count[v];
    }
    return u / (static_cast<double>(x_value.size()) * static_cast<double>(y_value.size()));
  }
};

std::vector<TaskComparison> compare_tasks(const ScoreMatrix& x, const ScoreMatrix& y) {
  require_scores(x);
  require_scores(y);
  require(x.num_tasks() == y.num_tasks(), "probability of improvement needs the same tasks");
  std::vector<TaskComparison> tasks;
  for (std::size_t t = 0; t < x.num_tasks(); ++t) tasks.emplace_back(x.task_scores(t), y.task_scores(t));
  return tasks;
}

// Replications per generator stream: the threads' unit of work.
constexpr std::size_t kBlock = 500;

// Percentile bootstrap: `make_replicate()` gives a function, with scratch of its own, that writes
// one replication of every statistic from a generator; the CI of statistic k is the pair of
// percentiles of its reps values. Block b of replications draws from stream (seed, {stream, b}),
// so the numbers are the same whatever the number of threads (options.jobs) computing the blocks.
template <class MakeReplicate>
std::vector<IntervalEstimate> percentile_intervals(const std::vector<double>& points, const BootstrapOptions& options,
                                                   std::uint32_t stream, MakeReplicate&& make_replicate) {
  require(options.reps > 0, "reps must be positive");
  require(options.confidence > 0 && options.confidence < 1, "confidence must be in (0, 1)");
  const std::size_t num_statistics = points.size(), reps = options.reps, blocks = (reps + kBlock - 1) / kBlock;
  std::vector<double> replications(num_statistics * reps);
  std::atomic<std::size_t> next_block{0};
  std::mutex progress_mutex;
  std::size_t done = 0;
  const auto work = [&] {
    auto replicate = make_replicate();
    std::vector<double> out(num_statistics);
    for (std::size_t b; (b = next_block++) < blocks;) {
      Generator generator(SeedSequence(options.seed, {stream, static_cast<std::uint32_t>(b)}));
      const std::size_t begin = b * kBlock, end = std::min(reps, begin + kBlock);
      for (std::size_t rep = begin; rep < end; ++rep) {
        replicate(generator, std::span<double>(out));
        for (std::size_t k = 0; k < num_statistics; ++k) replications[k * reps + rep] = out[k];
      }
      if (options.progress) {
        const std::lock_guard lock(progress_mutex);
        options.progress(done += end - begin, reps);
      }
    }
  };
  {
    std::vector<std::jthread> helpers;
    for (std::size_t t = 1; t < std::min<std::size_t>(std::max(options.jobs, 1), blocks); ++t)
      helpers.emplace_back(work);
    work();
  }
  const double tail = 100 * (1 - options.confidence) / 2;
  std::vector<IntervalEstimate> estimates;
  for (std::size_t k = 0; k < num_statistics; ++k) {
    std::span<double> values(replications.data() + k * reps, reps);
    estimates.push_back({points[k], percentile(values, tail), percentile(values, 100 - tail)});
  }
  return estimates;
}

// Stratified resampling: each task's num_runs runs drawn with replacement from that task's runs.
// visit(task, cell) gets each draw, the cell as an index into ScoreMatrix::values().
template <class Visit>
void stratified_draws(std::size_t num_runs, std::size_t num_tasks, Generator& generator, Visit&& visit) {
  for (std::size_t t = 0; t < num_tasks; ++t)
    for (std::size_t k = 0; k < num_runs; ++k) visit(t, t * num_runs + generator.below(num_runs));
}

std::vector<IntervalEstimate> aggregate_intervals(const ScoreMatrix& scores, std::span<const Metric> metrics,
                                                  const BootstrapOptions& options, double gamma, std::uint32_t stream) {
  require_scores(scores);
  std::vector<double> points;
  for (Metric m : metrics) points.push_back(aggregate(scores, m, gamma));
  const auto wants = [&](Metric m) { return std::find(metrics.begin(), metrics.end(), m) != metrics.end(); };
  const bool wants_iqm = wants(Metric::iqm), wants_gap = wants(Metric::optimality_gap);

  const std::size_t runs = scores.num_runs(), tasks = scores.num_tasks(), total = runs * tasks;
  const auto values = scores.values();
  const SortedPool pool(wants_iqm ? values : std::span<const double>{});
  return percentile_intervals(points, options, stream, [&] {
    return [&, counts = std::vector<std::uint32_t>(pool.sorted.size()), task_means = std::vector<double>(tasks),
            scratch = std::vector<double>(tasks)](Generator& g, std::span<double> out) mutable {
      std::fill(task_means.begin(), task_means.end(), 0.0);
      double clipped_sum = 0;  // of min(score, gamma), for the optimality gap
      stratified_draws(runs, tasks, g, [&](std::size_t task, std::size_t cell) {
        task_means[task] += values[cell];
        if (wants_gap) clipped_sum += std::min(values[cell], gamma);
        if (wants_iqm) ++counts[pool.position[cell]];
      });
      for (double& m : task_means) m /= static_cast<double>(runs);
      for (std::size_t k = 0; k < metrics.size(); ++k) {
        switch (metrics[k]) {
          case Metric::mean:
            out[k] = std::accumulate(task_means.begin(), task_means.end(), 0.0) / static_cast<double>(tasks);
            break;
          case Metric::median:
            scratch = task_means;  // median_of reorders
            out[k] = median_of(scratch);
            break;
          case Metric::iqm: out[k] = pool.trimmed_mean(counts, total); break;
          case Metric::optimality_gap: out[k] = gamma - clipped_sum / static_cast<double>(total); break;
        }
      }
      if (wants_iqm) std::fill(counts.begin(), counts.end(), 0u);
    };
  });
}

}  // namespace

ScoreMatrix::ScoreMatrix(std::size_t num_runs, std::size_t num_tasks, double fill)
    : num_runs_(num_runs), num_tasks_(num_tasks), scores_(num_runs * num_tasks, fill) {}

ScoreMatrix ScoreMatrix::from_runs(const std::vector<std::vector<double>>& runs) {
  ScoreMatrix m(runs.size(), runs.empty() ? 0 : runs[0].size());
  for (std::size_t r = 0; r < runs.size(); ++r) {
    require(runs[r].size() == m.num_tasks_, "every run needs a score for every task");
    for (std::size_t t = 0; t < m.num_tasks_; ++t) m.at(r, t) = runs[r][t];
  }
  return m;
}

ScoreMatrix ScoreMatrix::from_tasks(const std::vector<std::vector<double>>& tasks) {
  ScoreMatrix m(tasks.empty() ? 0 : tasks[0].size(), tasks.size());
  for (std::size_t t = 0; t < tasks.size(); ++t) {
    require(tasks[t].size() == m.num_runs_, "every task needs the same number of runs");
    std::copy(tasks[t].begin(), tasks[t].end(), m.scores_.begin() + static_cast<std::ptrdiff_t>(t * m.num_runs_));
  }
  return m;
}

double normalize_score(double x, double min, double tau) { return (x - min) / (tau - min); }

ScoreMatrix normalize_scores(const ScoreMatrix& scores, double min, double tau) {
  ScoreMatrix normalized = scores;
  for (std::size_t t = 0; t < scores.num_tasks(); ++t)
    for (std::size_t r = 0; r < scores.num_runs(); ++r)
      normalized.at(r, t) = normalize_score(scores.at(r, t), min, tau);
  return normalized;
}

double aggregate_mean(const ScoreMatrix& scores) {
  const auto means = task_means_of(scores);
  return std::accumulate(means.begin(), means.end(), 0.0) / static_cast<double>(means.size());
}

double aggregate_median(const ScoreMatrix& scores) {
  auto means = task_means_of(scores);
  return median_of(means);
}

double aggregate_iqm(const ScoreMatrix& scores) {
  require_scores(scores);
  // Selection, not a sort: the values ranked low..high-1 are those between two partitions.
  std::vector<double> v(scores.values().begin(), scores.values().end());
  const std::size_t low = lower_cut(v.size()), high = v.size() - low;
  const auto kept_begin = v.begin() + static_cast<std::ptrdiff_t>(low);
  const auto kept_end = v.begin() + static_cast<std::ptrdiff_t>(high);
  std::nth_element(v.begin(), kept_begin, v.end());
  if (kept_end != v.end()) std::nth_element(kept_begin, kept_end, v.end());
  return std::accumulate(kept_begin, kept_end, 0.0) / static_cast<double>(high - low);
}

double aggregate_optimality_gap(const ScoreMatrix& scores, double gamma) {
  require_scores(scores);
  double clipped_sum = 0;
  for (double x : scores.values()) clipped_sum += std::min(x, gamma);
  return gamma - clipped_sum / static_cast<double>(scores.values().size());
}

double aggregate(const ScoreMatrix& scores, Metric metric, double gamma) {
  switch (metric) {
    case Metric::median: return aggregate_median(scores);
    case Metric::iqm: return aggregate_iqm(scores);
    case Metric::mean: return aggregate_mean(scores);
    case Metric::optimality_gap: return aggregate_optimality_gap(scores, gamma);
  }
  throw std::invalid_argument("stats: unknown metric");
}

double probability_of_improvement(const ScoreMatrix& x, const ScoreMatrix& y) {
  double sum = 0;
  for (const auto& task : compare_tasks(x, y)) {
    std::vector<std::uint32_t> x_count(task.num_values), y_count(task.num_values);
    for (auto v : task.x_value) ++x_count[v];
    for (auto v : task.y_value) ++y_count[v];
    sum += task.improvement(x_count, y_count);
  }
  return sum / static_cast<double>(x.num_tasks());
}

std::vector<double> run_score_distribution(const ScoreMatrix& scores, std::span<const double> taus) {
  require_scores(scores);
  std::vector<double> fractions;
  for (double tau : taus) {
    const auto values = scores.values();
    const auto above = std::count_if(values.begin(), values.end(), [&](double x) { return x > tau; });
    fractions.push_back(static_cast<double>(above) / static_cast<double>(values.size()));
  }
  return fractions;
}

double percentile(std::span<double> values, double q) {
  require(!values.empty(), "percentile of nothing");
  require(q >= 0 && q <= 100, "percentile q must be in [0, 100]");
  // numpy's "linear" method: virtual index (n - 1) * q / 100 between two order statistics.
  const double index = static_cast<double>(values.size() - 1) * (q / 100);
  const auto below = static_cast<std::size_t>(std::floor(index));
  const double t = index - static_cast<double>(below);
  const auto at = values.begin() + static_cast<std::ptrdiff_t>(below);
  std::nth_element(values.begin(), at, values.end());
  const double a = *at;
  const double b = below + 1 < values.size() ? *std::min_element(at + 1, values.end()) : a;
  // numpy's _lerp: from the nearer end, so t = 0 and t = 1 give the order statistics exactly.
  const double diff = b - a;
  return t >= 0.5 ? b - diff * (1 - t) : a + diff * t;
}

std::vector<IntervalEstimate> interval_estimates(const ScoreMatrix& scores, std::span<const Metric> metrics,
                                                 const BootstrapOptions& options, double gamma) {
  return aggregate_intervals(scores, metrics, options, gamma, 0);
}

IntervalEstimate interval_estimate(const ScoreMatrix& scores, Metric metric, const BootstrapOptions& options,
                                   double gamma) {
  return interval_estimates(scores, std::span<const Metric>(&metric, 1), options, gamma)[0];
}

IntervalEstimate probability_of_improvement_interval(const ScoreMatrix& x, const ScoreMatrix& y,
                                                     const BootstrapOptions& options) {
  const auto tasks = compare_tasks(x, y);
  const auto make_replicate = [&] {
    return [&, x_count = std::vector<std::uint32_t>(), y_count = std::vector<std::uint32_t>()](
               Generator& g, std::span<double> out) mutable {
      double sum = 0;
      for (const auto& task : tasks) {
        x_count.assign(task.num_values, 0), y_count.assign(task.num_values, 0);
        for (std::size_t k = 0; k < task.x_value.size(); ++k) ++x_count[task.x_value[g.below(task.x_value.size())]];
        for (std::size_t k = 0; k < task.y_value.size(); ++k) ++y_count[task.y_value[g.below(task.y_value.size())]];
        sum += task.improvement(x_count, y_count);
      }
      out[0] = sum / static_cast<double>(tasks.size());
    };
  };
  return percentile_intervals({probability_of_improvement(x, y)}, options, 0, make_replicate)[0];
}

std::vector<IntervalEstimate> sample_efficiency_curve(std::span<const ScoreMatrix> points,
                                                      const BootstrapOptions& options) {
  constexpr Metric iqm[] = {Metric::iqm};
  std::vector<IntervalEstimate> curve;
  for (std::size_t i = 0; i < points.size(); ++i)
    curve.push_back(aggregate_intervals(points[i], iqm, options, 1.0, static_cast<std::uint32_t>(i))[0]);
  return curve;
}

std::vector<IntervalEstimate> performance_profile(const ScoreMatrix& scores, std::span<const double> taus,
                                                  const BootstrapOptions& options) {
  require_scores(scores);
  // Each cell's bin is how many taus lie below its score, so one histogram per replication gives
  // every tau's fraction at once.
  std::vector<double> sorted_taus(taus.begin(), taus.end());
  std::sort(sorted_taus.begin(), sorted_taus.end());
  const auto taus_below = [&](double x) {
    return static_cast<std::size_t>(std::lower_bound(sorted_taus.begin(), sorted_taus.end(), x) - sorted_taus.begin());
  };
  std::vector<std::uint32_t> bin;
  for (double x : scores.values()) bin.push_back(static_cast<std::uint32_t>(taus_below(x)));
  std::vector<std::size_t> rank;  // of each tau, as given, among sorted_taus
  for (double tau : taus) rank.push_back(taus_below(tau));

  const std::size_t runs = scores.num_runs(), tasks = scores.num_tasks();
  const double total = static_cast<double>(runs * tasks);
  const auto make_replicate = [&] {
    // above[k]: the fraction of scores above sorted_taus[k]
    return [&, histogram = std::vector<std::uint32_t>(taus.size() + 1), above = std::vector<double>(taus.size())](
               Generator& g, std::span<double> out) mutable {
      std::fill(histogram.begin(), histogram.end(), 0u);
      stratified_draws(runs, tasks, g, [&](std::size_t, std::size_t cell) { ++histogram[bin[cell]]; });
      double count = 0;
      for (std::size_t k = taus.size(); k-- > 0;) {
        count += histogram[k + 1];
        above[k] = count / total;
      }
      for (std::size_t i = 0; i < taus.size(); ++i) out[i] = above[rank[i]];
    };
  };
  return percentile_intervals(run_score_distribution(scores, taus), options, 0, make_replicate);
}

namespace paper {

std::vector<double> upsample(std::span<const double> x, std::size_t new_len) {
  require(!x.empty(), "upsample of nothing");
  // np.linspace(0, 1, num): i * (1 / (num - 1)), the last point set to 1 exactly.
  const auto linspace = [](std::size_t num) {
    std::vector<double> points(num);
    const double step = num > 1 ? 1.0 / static_cast<double>(num - 1) : 0.0;
    for (std::size_t i = 0; i < num; ++i) points[i] = static_cast<double>(i) * step;
    if (num > 1) points.back() = 1.0;
    return points;
  };
  const auto xp = linspace(x.size());
  std::vector<double> resampled;
  // np.interp: j with xp[j] <= at < xp[j + 1], slope * (at - xp[j]) + fp[j]; fp[j] itself on a knot.
  for (double at : linspace(new_len)) {
    const auto j = static_cast<std::size_t>(std::upper_bound(xp.begin(), xp.end(), at) - xp.begin()) - 1;
    if (j + 1 >= xp.size() || xp[j] == at) {
      resampled.push_back(x[j]);
    } else {
      const double slope = (x[j + 1] - x[j]) / (xp[j + 1] - xp[j]);
      resampled.push_back(slope * (at - xp[j]) + x[j]);
    }
  }
  return resampled;
}

namespace {
std::size_t longest(const std::vector<std::vector<double>>& sequences) {
  require(!sequences.empty(), "no seeds");
  std::size_t max_len = 0;
  for (const auto& s : sequences) {
    require(!s.empty(), "a seed without episodes");
    max_len = std::max(max_len, s.size());
  }
  return max_len;
}

double minimum(const std::vector<std::vector<double>>& sequences) {
  double min = sequences[0][0];
  for (const auto& s : sequences) min = std::min(min, *std::min_element(s.begin(), s.end()));
  return min;
}
}  // namespace

NetworkScores network_scores(const std::vector<std::vector<double>>& seed_scores, double tau) {
  NetworkScores network;
  network.max_len = longest(seed_scores);
  std::vector<std::vector<double>> resampled;
  for (const auto& s : seed_scores) resampled.push_back(upsample(s, network.max_len));
  network.min = minimum(resampled);
  network.scores = normalize_scores(ScoreMatrix::from_tasks(resampled), network.min, tau);
  return network;
}

std::vector<ScoreMatrix> sample_efficiency_points(const std::vector<std::vector<double>>& seed_scores, double tau,
                                                  std::size_t num_points) {
  const std::size_t max_len = longest(seed_scores);
  std::vector<std::vector<double>> downsampled;
  for (const auto& s : seed_scores) downsampled.push_back(upsample(upsample(s, max_len), num_points));
  const double min = minimum(downsampled);
  std::vector<ScoreMatrix> points;
  for (std::size_t p = 0; p < num_points; ++p) {
    ScoreMatrix point(seed_scores.size(), 1);
    for (std::size_t seed = 0; seed < seed_scores.size(); ++seed)
      point.at(seed, 0) = normalize_score(downsampled[seed][p], min, tau);
    points.push_back(std::move(point));
  }
  return points;
}

}  // namespace paper

}  // namespace rle::engine::stats
