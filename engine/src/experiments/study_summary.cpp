#include "experiments/study_summary.hpp"

#include <algorithm>
#include <map>
#include <set>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "experiments/stats.hpp"
#include "io/files.hpp"
#include "io/json.hpp"
#include "io/run_files.hpp"

namespace fs = std::filesystem;

namespace rle::engine {
namespace {

std::string interval(const Json& estimate, int digits = 3) {
  return fmt::format("{:.{}f} [{:.{}f}, {:.{}f}]", estimate.at("point").get<double>(), digits,
                     estimate.at("lower").get<double>(), digits, estimate.at("upper").get<double>(), digits);
}

// The aggregates of one protocol: a row per (scope, experiment).
std::string aggregates(const Json& rows, const char* count) {
  std::string out =
      fmt::format("| scope | experiment | {} | IQM [95% CI] | optimality gap [95% CI] | median | mean |\n", count);
  out += "|---|---|---|---|---|---|---|\n";
  for (const auto& r : rows)
    out += fmt::format("| {} | {} | {} | {} | {} | {} | {} |\n", r.at("env").get<std::string>(),
                       r.at("algorithm").get<std::string>(), integer(r.at(count)), interval(r.at("iqm")),
                       interval(r.at("optimality_gap")), interval(r.at("median")), interval(r.at("mean")));
  return out;
}

std::string improvements(const Json& rows) {
  if (rows.empty()) return "No pairs were compared.\n";
  std::string out = "| scope | X | Y | P(X > Y) [95% CI] |\n|---|---|---|---|\n";
  for (const auto& r : rows)
    out += fmt::format("| {} | {} | {} | {} |\n", r.at("env").get<std::string>(), r.at("x").get<std::string>(),
                       r.at("y").get<std::string>(), interval(r));
  return out;
}

std::string fenced(const fs::path& file) { return "```text\n" + read_file(file) + "```\n"; }

// Per (environment, experiment): the mean over runs with a 95% percentile-bootstrap CI over runs.
std::string dependence_table(const std::vector<BatchDependence>& rows) {
  std::map<std::pair<std::string, std::string>, std::vector<const BatchDependence*>> groups;
  for (const auto& r : rows) groups[{r.env, r.experiment}].push_back(&r);
  std::string out =
      "| environment | experiment | runs | states per run | mean \\|Q alone - Q in minibatch\\| [95% CI] | mean "
      "\\|Q\\| "
      "| P(greedy action differs) [95% CI] |\n|---|---|---|---|---|---|---|\n";
  for (const auto& [key, members] : groups) {
    const auto& group = members;  // clang 14 cannot capture a structured binding
    auto ci = [&](double BatchDependence::*field) {
      std::vector<std::vector<double>> runs;
      for (const auto* r : group) runs.push_back({r->*field});
      const auto e = stats::interval_estimate(stats::ScoreMatrix::from_runs(runs), stats::Metric::mean,
                                              {.reps = 10'000, .seed = 0});
      return fmt::format("{:.4g} [{:.4g}, {:.4g}]", e.point, e.lower, e.upper);
    };
    double q = 0;
    for (const auto* r : group) q += r->mean_abs_q / static_cast<double>(group.size());
    out += fmt::format("| {} | {} | {} | {} | {} | {:.4g} | {} |\n", key.first, key.second, group.size(),
                       group.front()->states, ci(&BatchDependence::mean_abs_difference), q,
                       ci(&BatchDependence::action_disagreement));
  }
  return out;
}

}  // namespace

void write_study_summary(const StudyFile& s, const fs::path& out, const std::vector<BatchDependence>& dependence,
                         const std::string& figure_note) {
  const std::string report_file = (out / "report" / "report.json").string();
  const Json report = parse_json(read_file(report_file), report_file);
  std::set<std::string> envs;
  std::set<std::uint64_t> seeds;
  double run_seconds = 0;
  std::size_t runs = 0;
  for (const auto& entry : fs::recursive_directory_iterator(out / "runs"))
    if (entry.path().filename() == RunFiles::kSummary) {
      const Summary summary = read_summary(entry.path());
      envs.insert(summary.env), seeds.insert(summary.seed);
      run_seconds += summary.timing.wall_time_s, ++runs;
    }
  std::string labels;
  for (const auto& e : s.experiments) labels += (labels.empty() ? "" : ", ") + e.label;
  std::string md = fmt::format("# Study `{}`\n\n", s.name);
  md += fmt::format(
      "Written by `engine study {}`; every number below comes from a file of this directory "
      "(report/report.json, table2_best.txt, table2_final.txt, batch_dependence.csv, runs/).\n\n",
      s.file.string());
  md += fmt::format("- {} runs: {} experiments ({}) on {} environments ({}), {} seeds in all.\n", runs,
                    s.experiments.size(), labels, envs.size(), fmt::join(envs, ", "), seeds.size());
  md += s.eval_freq > 0 ? fmt::format(
                              "- Greedy evaluations during training every {} steps, {} episodes each "
                              "(each run's evals.csv; the standard protocol's curves use them).\n",
                              s.eval_freq, s.eval_episodes)
                        : std::string("- No evaluations during training.\n");
  md += fmt::format(
      "- Statistics: {} bootstrap replications, seed {} (report/); the training loops took {:.1f} h "
      "of one core in all.\n\n",
      integer(report.at("reps")), integer(report.at("seed")), run_seconds / 3600);
  md += fmt::format(
      "## Standard protocol\n\nOne score per run, the mean greedy return of its {} model; runs = "
      "seeds, tasks = environments; scores normalised (x - min) / (tau - min) with one minimum per "
      "environment (report.txt gives them).\n\n",
      s.score);
  md += aggregates(report.at("standard"), "runs") + "\nProbability of improvement:\n\n" +
        improvements(report.at("standard_probability_of_improvement"));
  md +=
      "\n## Paper protocol\n\nAs the paper's code applied rliable: each seed's training-episode scores resampled to "
      "the network's longest episode count, normalised with that network's own minimum, episodes as runs and "
      "seeds as tasks (its intervals ignore seed-to-seed variation).\n\n";
  md += aggregates(report.at("paper"), "seeds") + "\nProbability of improvement:\n\n" +
        improvements(report.at("paper_probability_of_improvement"));
  md += fmt::format("\n## Table 2\n\nGreedy play of each run's best model (the paper's rule), {} episodes:\n\n",
                    s.table_episodes) +
        fenced(out / "table2_best.txt") + "\nAnd of each run's final model:\n\n" + fenced(out / "table2_final.txt");
  if (!dependence.empty())
    md += fmt::format(
              "\n## Batch dependence of the final models\n\nFor each run's final model, {} minibatches of its "
              "batch size of states its epsilon-greedy policy visits at the end of training: each state's "
              "Q-values alone (batch 1, how it acts) against inside a shuffled minibatch of them (how it learns), "
              "in eval mode; 95% CIs bootstrap the runs (batch_dependence.csv has every run).\n\n",
              s.batch_dependence_minibatches) +
          dependence_table(dependence);
  md += "\n## Figures\n\n";
  if (!figure_note.empty()) {
    md += figure_note + ".\n";
  } else {
    std::vector<std::string> files;
    for (const auto& f : fs::directory_iterator(out / "figures"))
      if (f.path().extension() == ".png") files.push_back(f.path().filename().string());
    std::sort(files.begin(), files.end());
    for (const auto& f : files) md += fmt::format("- [{}](figures/{})\n", f.substr(0, f.size() - 4), f);
  }
  write_file_atomic(out / "summary.md", md);
}

}  // namespace rle::engine
