#include "experiments/sweep.hpp"

#include <algorithm>
#include <cstdio>

#include "errors.hpp"
#include "experiments/launch.hpp"
#include "runtime/threads.hpp"
#include "setup/load.hpp"

namespace fs = std::filesystem;

namespace rle::engine {
namespace {

// Every combination of the grid axes, each as a list of "table.key=value" overrides.
std::vector<std::vector<std::string>> grid_points(const std::vector<std::string>& grids) {
  std::vector<std::vector<std::string>> points{{}};
  for (const auto& axis : grids) {
    const auto eq = axis.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == axis.size())
      throw BadInput("--grid " + axis + ": expected table.key=value1,value2,...");
    const std::string key = axis.substr(0, eq);
    std::vector<std::string> values;
    for (std::size_t start = eq + 1; start <= axis.size();) {
      const auto comma = std::min(axis.find(',', start), axis.size());
      values.push_back(axis.substr(start, comma - start));
      start = comma + 1;
    }
    std::vector<std::vector<std::string>> next;
    for (const auto& point : points)
      for (const auto& v : values) {
        auto extended = point;
        extended.push_back(key + "=" + v);
        next.push_back(std::move(extended));
      }
    points = std::move(next);
  }
  return points;
}

// A grid point's part of an experiment label: what differs, "heads=1" for "network.heads=1"; a
// plugin keeps its table, "env.plugin=acrobot".
std::string grid_label(const std::string& point) {
  const auto dot = point.find('.'), eq = point.find('=');
  if (dot >= eq || point.compare(dot + 1, eq - dot - 1, "plugin") == 0) return point;
  return point.substr(dot + 1);
}

// Every run of the sweep, expanded and validated before any starts, and the plugins it can use.
struct Expansion {
  std::vector<RunSpec> runs;
  std::vector<std::string> plugin_hashes;
};

Expansion expand(const SweepOptions& options, const std::vector<std::vector<std::string>>& points,
                 const std::vector<std::uint64_t>& seeds) {
  Expansion out;
  for (const auto& config : options.configs) {
    for (const auto& point : points) {
      std::vector<std::string> sets = options.sets;
      sets.insert(sets.end(), point.begin(), point.end());
      const auto [registry, plan] = load_setup(config, {sets, std::nullopt}, options.plugin_paths);
      if (out.plugin_hashes.empty()) out.plugin_hashes = plugin_hashes(registry);
      std::string name = plan.name(), label = plan.label();
      for (const auto& p : point) name += "__" + p, label += " " + grid_label(p);
      for (const auto seed : seeds.empty() ? std::vector<std::uint64_t>{plan.seed()} : seeds) {
        const fs::path dir = options.out / name / ("seed_" + std::to_string(seed));
        out.runs.push_back({config, name, label, seed, sets, dir,
                            options.out / "logs" / (name + "_seed_" + std::to_string(seed) + ".log")});
      }
    }
  }
  return out;
}

}  // namespace

std::vector<std::uint64_t> paper_seeds(std::size_t n) {
  std::vector<std::uint64_t> seeds;
  for (std::size_t k = 0; k < n; ++k) seeds.push_back(1693526400ull + 86400ull * k);
  return seeds;
}

std::vector<std::uint64_t> parse_seeds(const std::string& text) {
  if (text == "paper") return paper_seeds();
  auto number = [&](const std::string& s) {
    std::size_t used = 0;
    unsigned long long v = 0;
    try {
      v = std::stoull(s, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (s.empty() || used != s.size() || s[0] == '-')
      throw BadInput("--seeds " + text + ": expected paper, a count N, or a list a,b,c of non-negative integers");
    return static_cast<std::uint64_t>(v);
  };
  if (text.find(',') == std::string::npos) {
    const auto n = number(text);
    if (n < 1 || n > 20)
      throw BadInput("--seeds " + text + ": a count must be 1..20 (the paper's seeds); list seeds with a,b,c");
    return paper_seeds(n);
  }
  std::vector<std::uint64_t> seeds;
  for (std::size_t start = 0; start <= text.size();) {
    const auto comma = std::min(text.find(',', start), text.size());
    seeds.push_back(number(text.substr(start, comma - start)));
    start = comma + 1;
  }
  return seeds;
}

int sweep(const SweepOptions& options) {
  if (options.configs.empty()) throw BadInput("engine sweep: expected at least one CONFIG");
  if (options.jobs < 1) throw BadInput("--jobs must be >= 1");
  if (options.backend != "local" && options.backend != "slurm")
    throw BadInput("--backend " + options.backend + ": expected local or slurm");
  const std::vector<std::uint64_t> seeds =
      options.seeds.empty() ? std::vector<std::uint64_t>{} : parse_seeds(options.seeds);
  const auto points = grid_points(options.grids);
  const Expansion expansion = expand(options, points, seeds);
  std::fprintf(stderr,
               "sweep: %zu runs (%zu configs x %zu grid points x %zu seeds), %d at a time, %d thread(s) each, %s "
               "backend -> %s\n",
               expansion.runs.size(), options.configs.size(), points.size(),
               seeds.empty() ? std::size_t{1} : seeds.size(), options.jobs, std::max(1, allowed_cores() / options.jobs),
               options.backend.c_str(), options.out.string().c_str());
  const ManifestHeader header{"sweep", options.configs, options.sets, options.grids, seeds, expansion.plugin_hashes};
  return launch(expansion.runs, {options.jobs, options.backend, options.out, options.plugin_paths}, header);
}

}  // namespace rle::engine
