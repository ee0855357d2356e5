// rliable's statistics: hand-computed values on tiny inputs, bootstrap properties, and the paper's
// published CartPole numbers recomputed from its training logs.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "experiments/stats.hpp"
#include "io/run_files.hpp"
#include "rle/random.hpp"

namespace stats = rle::engine::stats;
using stats::Metric;
using stats::ScoreMatrix;

namespace {

constexpr const char* kDqnEpisodes = RLE_TEST_PAPER_DIR "/CartPole-v1_DQN_episodes.csv";
constexpr const char* kTqnEpisodes = RLE_TEST_PAPER_DIR "/CartPole-v1_TQN_episodes.csv";

// A num_runs x num_tasks matrix of uniform scores in [0, 1) from its own stream.
ScoreMatrix uniform_scores(std::size_t num_runs, std::size_t num_tasks, std::uint64_t seed) {
  rle::Generator generator(seed);
  ScoreMatrix scores(num_runs, num_tasks);
  for (std::size_t t = 0; t < num_tasks; ++t)
    for (std::size_t r = 0; r < num_runs; ++r) scores.at(r, t) = generator.random();
  return scores;
}

// A paper episodes CSV as each seed's scores in episode order.
std::vector<std::vector<double>> read_seed_scores(const std::string& path) {
  std::map<std::int64_t, std::vector<std::pair<std::int64_t, double>>> by_seed;
  for (const auto& row : rle::engine::read_rows<rle::engine::PaperEpisodeRow>(path))
    by_seed[row.seed].emplace_back(row.episode, row.score);
  std::vector<std::vector<double>> seed_scores;
  for (auto& [seed, episodes] : by_seed) {
    std::sort(episodes.begin(), episodes.end());
    auto& scores = seed_scores.emplace_back();
    for (const auto& [episode, score] : episodes) scores.push_back(score);
  }
  return seed_scores;
}

}  // namespace

TEST_CASE("ScoreMatrix is scores[run][task]") {
  const auto m = ScoreMatrix::from_runs({{1, 2, 3}, {4, 5, 6}});
  CHECK(m.num_runs() == 2);
  CHECK(m.num_tasks() == 3);
  CHECK(m.at(1, 0) == 4);
  CHECK(m.at(0, 2) == 3);
  CHECK(std::vector<double>(m.task_scores(1).begin(), m.task_scores(1).end()) == std::vector<double>{2, 5});
  const auto t = ScoreMatrix::from_tasks({{1, 4}, {2, 5}, {3, 6}});
  CHECK(std::equal(t.values().begin(), t.values().end(), m.values().begin(), m.values().end()));
  CHECK_THROWS_AS(ScoreMatrix::from_runs({{1, 2}, {3}}), std::invalid_argument);
  CHECK_THROWS_AS(stats::aggregate_mean(ScoreMatrix()), std::invalid_argument);
}

TEST_CASE("aggregate mean and median are over per-task means") {
  // Task means 2, 6, 4 (odd number of tasks).
  const auto odd = ScoreMatrix::from_runs({{1, 5, 4}, {3, 7, 4}});
  CHECK(stats::aggregate_mean(odd) == doctest::Approx(4.0));
  CHECK(stats::aggregate_median(odd) == 4.0);
  // Task means 1, 10, 3, 2 (even): median of the middle pair 2 and 3.
  const auto even = ScoreMatrix::from_runs({{0, 10, 3, 2}, {2, 10, 3, 2}});
  CHECK(stats::aggregate_mean(even) == doctest::Approx(4.0));
  CHECK(stats::aggregate_median(even) == 2.5);
}

TEST_CASE("IQM follows scipy's trim_mean cut, int(0.25 n) values off each end") {
  // n = 4: cut 1 -> mean(2, 3).
  CHECK(stats::aggregate_iqm(ScoreMatrix::from_runs({{4, 1}, {3, 2}})) == 2.5);
  // n = 5: cut 1 -> mean(2, 3, 4); pooling across tasks, not per task.
  CHECK(stats::aggregate_iqm(ScoreMatrix::from_runs({{5, 1, 3, 2, 100}})) == doctest::Approx(10.0 / 3));
  // n = 7: cut 1 -> mean of 2..6 = 4.
  CHECK(stats::aggregate_iqm(ScoreMatrix::from_runs({{7}, {1}, {6}, {2}, {5}, {3}, {4}})) == 4.0);
  // n = 8: cut 2 -> mean(3, 4, 5, 6), the outliers ignored.
  CHECK(stats::aggregate_iqm(ScoreMatrix::from_runs({{-100, 3, 4, 1000}, {5, 6, 2, 7}})) == 4.5);
}

TEST_CASE("optimality gap is gamma - mean(min(scores, gamma))") {
  const auto m = ScoreMatrix::from_runs({{0.5, 1.5}, {0.0, 0.9}});
  CHECK(stats::aggregate_optimality_gap(m) == doctest::Approx((0.5 + 0 + 1 + 0.1) / 4));
  CHECK(stats::aggregate_optimality_gap(m, 2.0) == doctest::Approx((1.5 + 0.5 + 2 + 1.1) / 4));
  CHECK(stats::aggregate(m, Metric::optimality_gap) == stats::aggregate_optimality_gap(m));
}

TEST_CASE("probability of improvement counts ties as one half") {
  // X = {1, 2, 3}, Y = {2, 2, 4}: 3 beats both 2s, 2 ties both 2s (2 x 1/2): U = 3 of 9 pairs.
  const auto x = ScoreMatrix::from_runs({{1}, {2}, {3}});
  const auto y = ScoreMatrix::from_runs({{2}, {2}, {4}});
  CHECK(stats::probability_of_improvement(x, y) == doctest::Approx(1.0 / 3));
  CHECK(stats::probability_of_improvement(y, x) == doctest::Approx(2.0 / 3));
  CHECK(stats::probability_of_improvement(x, x) == 0.5);
  // Averaged over tasks; run counts may differ: task 0 P = 1, task 1 P(2 > {1, 3}) = 1/2.
  const auto a = ScoreMatrix::from_runs({{5, 2}});
  const auto b = ScoreMatrix::from_runs({{1, 1}, {2, 3}});
  CHECK(stats::probability_of_improvement(a, b) == doctest::Approx(0.75));
  CHECK_THROWS_AS(stats::probability_of_improvement(a, ScoreMatrix::from_runs({{1}})), std::invalid_argument);
}

TEST_CASE("score normalisation") {
  CHECK(stats::normalize_score(254, 8, 500) == 0.5);
  CHECK(stats::normalize_score(-100, -500, -100) == 1.0);
  const auto n = stats::normalize_scores(ScoreMatrix::from_runs({{8, 500}, {131, 8}}), 8, 500);
  CHECK(n.at(0, 0) == 0.0);
  CHECK(n.at(0, 1) == 1.0);
  CHECK(n.at(1, 0) == 0.25);
}

TEST_CASE("percentile interpolates linearly like numpy.percentile") {
  // numpy.percentile([3, 1, 4, 1, 5, 9, 2, 6], [2.5, 97.5, 50, 0, 100, 33.3]).
  const std::vector<double> data{3, 1, 4, 1, 5, 9, 2, 6};
  const std::vector<std::pair<double, double>> cases{{2.5, 1.0}, {97.5, 8.475}, {50, 3.5},
                                                     {0, 1.0},   {100, 9.0},    {33.3, 2.331}};
  for (const auto& [q, expected] : cases) {
    auto values = data;
    CHECK(stats::percentile(values, q) == doctest::Approx(expected).epsilon(1e-12));
  }
}

TEST_CASE("bootstrap CIs: contain the estimate, shrink with more runs, fixed by the seed") {
  const auto few = uniform_scores(5, 3, 11), many = uniform_scores(50, 3, 12);
  const Metric metrics[] = {Metric::median, Metric::iqm, Metric::mean, Metric::optimality_gap};
  const stats::BootstrapOptions options{.reps = 2000, .seed = 7};
  const auto narrow = stats::interval_estimates(many, metrics, options);
  const auto wide = stats::interval_estimates(few, metrics, options);
  REQUIRE(narrow.size() == 4);
  for (std::size_t k = 0; k < 4; ++k) {
    CAPTURE(k);
    CHECK(narrow[k].point == stats::aggregate(many, metrics[k]));
    CHECK(narrow[k].lower <= narrow[k].point);
    CHECK(narrow[k].point <= narrow[k].upper);
    CHECK(wide[k].lower <= wide[k].point);
    CHECK(wide[k].point <= wide[k].upper);
    CHECK(narrow[k].upper - narrow[k].lower < 0.6 * (wide[k].upper - wide[k].lower));
  }
  // The same seed replays the same replications; one metric alone sees the same resamples.
  const auto again = stats::interval_estimates(many, metrics, options);
  const auto iqm_alone = stats::interval_estimate(many, Metric::iqm, options);
  const auto other = stats::interval_estimates(many, metrics, {.reps = 2000, .seed = 8});
  for (std::size_t k = 0; k < 4; ++k) {
    CHECK(again[k].lower == narrow[k].lower);
    CHECK(again[k].upper == narrow[k].upper);
    CHECK((other[k].lower != narrow[k].lower || other[k].upper != narrow[k].upper));
  }
  CHECK(iqm_alone.lower == narrow[1].lower);
  CHECK(iqm_alone.upper == narrow[1].upper);
}

TEST_CASE("bootstrap CIs are the same for any number of threads, and report their progress") {
  const auto scores = uniform_scores(40, 3, 13);
  const Metric metrics[] = {Metric::median, Metric::iqm, Metric::mean, Metric::optimality_gap};
  std::vector<std::size_t> seen;
  stats::BootstrapOptions one{.reps = 2300, .seed = 5};
  one.progress = [&](std::size_t done, std::size_t reps) {
    CHECK(reps == 2300);
    seen.push_back(done);
  };
  const auto serial = stats::interval_estimates(scores, metrics, one);
  CHECK(seen == std::vector<std::size_t>{500, 1000, 1500, 2000, 2300});  // blocks of 500, the last one short
  for (const int jobs : {2, 3, 8}) {
    CAPTURE(jobs);
    const auto parallel = stats::interval_estimates(scores, metrics, {.reps = 2300, .seed = 5, .jobs = jobs});
    for (std::size_t k = 0; k < 4; ++k) {
      CHECK(parallel[k].lower == serial[k].lower);
      CHECK(parallel[k].upper == serial[k].upper);
    }
    const auto x = uniform_scores(20, 3, 14);
    const auto a = stats::probability_of_improvement_interval(x, scores, {.reps = 1200, .seed = 2, .jobs = jobs});
    const auto b = stats::probability_of_improvement_interval(x, scores, {.reps = 1200, .seed = 2});
    CHECK(a.lower == b.lower);
    CHECK(a.upper == b.upper);
  }
}

TEST_CASE("bootstrap CIs of degenerate data have zero width") {
  // Each task's runs all equal, or a single run per task: every resample is the data itself.
  const auto constant = ScoreMatrix::from_runs({{0.3, 0.7}, {0.3, 0.7}, {0.3, 0.7}});
  const auto iqm = stats::interval_estimate(constant, Metric::iqm, {.reps = 500});
  CHECK(iqm.lower == doctest::Approx(0.5));
  CHECK(iqm.upper == doctest::Approx(0.5));
  const auto single = ScoreMatrix::from_runs({{0.1, 0.9, 0.4}});
  const auto median = stats::interval_estimate(single, Metric::median, {.reps = 500});
  CHECK(median.lower == 0.4);
  CHECK(median.upper == 0.4);
  // Scores at or above gamma leave no gap in any resample.
  const auto above_gamma = ScoreMatrix::from_runs({{1.5, 1.0}, {1.2, 3.0}, {4.0, 1.1}});
  const auto gap = stats::interval_estimate(above_gamma, Metric::optimality_gap, {.reps = 500});
  CHECK(gap.lower == 0.0);
  CHECK(gap.upper == 0.0);
}

TEST_CASE("probability of improvement CI resamples X and Y independently") {
  const auto x = uniform_scores(20, 3, 21), y = uniform_scores(20, 3, 22);
  const auto poi = stats::probability_of_improvement_interval(x, y, {.reps = 2000, .seed = 3});
  CHECK(poi.point == stats::probability_of_improvement(x, y));
  CHECK(poi.lower <= poi.point);
  CHECK(poi.point <= poi.upper);
  const auto same = stats::probability_of_improvement_interval(x, y, {.reps = 2000, .seed = 3});
  CHECK(same.lower == poi.lower);
  CHECK(same.upper == poi.upper);
  // X against itself: independent resamples make the replications symmetric about one half.
  const auto itself = stats::probability_of_improvement_interval(x, x, {.reps = 4000, .seed = 4});
  CHECK(itself.point == 0.5);
  CHECK(itself.lower < 0.45);
  CHECK(itself.lower + itself.upper == doctest::Approx(1.0).epsilon(0.02));
  // Every score of X + 1 beats every score of X, in every resample.
  const auto shifted = stats::normalize_scores(x, -1, 0);  // (x + 1) / 1
  const auto certain = stats::probability_of_improvement_interval(shifted, x, {.reps = 500});
  CHECK(certain.point == 1.0);
  CHECK(certain.lower == 1.0);
  CHECK(certain.upper == 1.0);
}

TEST_CASE("performance profile: fraction of all runs above each tau") {
  // Pooled scores 0.1, 0.2, 0.5, 0.5, 0.9, 1.0.
  const auto m = ScoreMatrix::from_runs({{0.1, 0.5}, {0.9, 0.2}, {0.5, 1.0}});
  const std::vector<double> taus{0.5, 0.0, 0.95, 1.0, 0.15};
  const auto expected = std::vector<double>{2.0 / 6, 1.0, 1.0 / 6, 0.0, 5.0 / 6};
  CHECK(stats::run_score_distribution(m, taus) == expected);
  const auto profile = stats::performance_profile(m, taus, {.reps = 2000, .seed = 5});
  REQUIRE(profile.size() == taus.size());
  for (std::size_t i = 0; i < taus.size(); ++i) {
    CAPTURE(i);
    CHECK(profile[i].point == expected[i]);
    CHECK(profile[i].lower <= profile[i].point);
    CHECK(profile[i].point <= profile[i].upper);
  }
  // Nothing lies above 1.0 and everything above 0.0 in every resample.
  CHECK(profile[3].upper == 0.0);
  CHECK(profile[1].lower == 1.0);
  // The profile is non-increasing in tau within each resample, so its bounds are too.
  CHECK(profile[4].lower >= profile[0].lower);
  CHECK(profile[0].upper >= profile[2].upper);
}

TEST_CASE("sample-efficiency curve: IQM with a CI per point") {
  // The second point's scores are (u + 1) / 2 for uniform u: higher.
  const std::vector<ScoreMatrix> points{uniform_scores(20, 2, 31),
                                        stats::normalize_scores(uniform_scores(20, 2, 32), -1, 1)};
  const auto curve = stats::sample_efficiency_curve(points, {.reps = 1000, .seed = 9});
  REQUIRE(curve.size() == 2);
  for (std::size_t p = 0; p < 2; ++p) {
    CHECK(curve[p].point == stats::aggregate_iqm(points[p]));
    CHECK(curve[p].lower <= curve[p].point);
    CHECK(curve[p].point <= curve[p].upper);
  }
  CHECK(curve[1].point > curve[0].point);
}

TEST_CASE("the paper's upsample is np.interp(linspace(0, 1, n), linspace(0, 1, len), x)") {
  CHECK(stats::paper::upsample(std::vector<double>{1, 2, 4}, 5) == std::vector<double>{1, 1.5, 2, 3, 4});
  // Bit for bit: numpy gives 4 - 2^-51 and 3 - 2^-51 at the interpolated points 3 and 5.
  CHECK(stats::paper::upsample(std::vector<double>{3, 7, 1, 5}, 7) ==
        std::vector<double>{3, 5, 7, 0x1.fffffffffffffp+1, 1, 0x1.7fffffffffffep+1, 5});
  const auto thirds = stats::paper::upsample(std::vector<double>{0, 10}, 4);
  CHECK(thirds[1] == 0x1.aaaaaaaaaaaaap+1);
  CHECK(thirds[3] == 10.0);
  CHECK(stats::paper::upsample(std::vector<double>{6}, 3) == std::vector<double>{6, 6, 6});
  // Downsampling keeps both ends.
  const auto down = stats::paper::upsample(std::vector<double>{1, 9, 2, 8, 3}, 2);
  CHECK(down == std::vector<double>{1, 3});
}

TEST_CASE("the paper's CartPole statistics from its training logs") {
  const auto dqn = stats::paper::network_scores(read_seed_scores(kDqnEpisodes), 500);
  const auto tqn = stats::paper::network_scores(read_seed_scores(kTqnEpisodes), 500);
  CHECK(dqn.max_len == 3386);
  CHECK(tqn.max_len == 4959);
  CHECK(dqn.min == 8.0);
  CHECK(tqn.min == 8.0);
  CHECK(dqn.scores.num_runs() == 3386);
  CHECK(dqn.scores.num_tasks() == 20);
  CHECK(tqn.scores.num_runs() == 4959);
  CHECK(tqn.scores.num_tasks() == 20);
  // The paper's statistics figure.
  CHECK(std::abs(stats::aggregate_median(dqn.scores) - 0.0211260481) < 1e-9);
  CHECK(std::abs(stats::aggregate_iqm(dqn.scores) - 0.0127821556) < 1e-9);
  CHECK(std::abs(stats::aggregate_median(tqn.scores) - 0.0053963687) < 1e-9);
  CHECK(std::abs(stats::aggregate_iqm(tqn.scores) - 0.0039414288) < 1e-9);
  // The same protocol through numpy 1.24 (mean, optimality gap, Mann-Whitney U by ranks).
  CHECK(std::abs(stats::aggregate_mean(dqn.scores) - 0.021243361259857332) < 1e-12);
  CHECK(std::abs(stats::aggregate_optimality_gap(tqn.scores) - 0.99044155652470978) < 1e-12);
  CHECK(std::abs(stats::probability_of_improvement(dqn.scores, tqn.scores) - 0.7179507996284239) < 1e-12);
}

TEST_CASE("the paper's sample-efficiency points from its training logs") {
  const auto points = stats::paper::sample_efficiency_points(read_seed_scores(kDqnEpisodes), 500);
  REQUIRE(points.size() == 11);
  CHECK(points[0].num_runs() == 20);
  CHECK(points[0].num_tasks() == 1);
  // IQM of points 0, 5 and 10 as numpy computes them.
  CHECK(std::abs(stats::aggregate_iqm(points[0]) - 0.021138211382112856) < 1e-12);
  CHECK(std::abs(stats::aggregate_iqm(points[5]) - 0.014920350422115253) < 1e-12);
  CHECK(std::abs(stats::aggregate_iqm(points[10]) - 0.051016260162600705) < 1e-12);
}
