#include "experiments/sweep.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <optional>
#include <thread>

#include <fmt/chrono.h>
#include <fmt/format.h>

#include "errors.hpp"
#include "io/files.hpp"
#include "io/json.hpp"
#include "io/run_files.hpp"
#include "io/sha256.hpp"
#include "runtime/stop.hpp"
#include "runtime/threads.hpp"
#include "setup/config.hpp"
#include "setup/load.hpp"

extern char** environ;
namespace fs = std::filesystem;

namespace rle::engine {
namespace {

struct RunSpec {
  fs::path config;
  std::string name;   // experiment name, grid point included: NAME__TABLE.KEY=V...
  std::string label;  // the experiment's label, grid point included: LABEL KEY=V...
  std::uint64_t seed;
  std::vector<std::string> sets;  // the sweep's --set, then the grid point's
  fs::path dir;
  fs::path log;
};

struct Outcome {
  std::string status;  // done, skipped (already done), failed (exit N), not run
  double seconds = 0;
};

fs::path self_executable() { return fs::read_symlink("/proc/self/exe"); }

std::string now_iso() {
  return fmt::format("{:%Y-%m-%dT%H:%M:%SZ}",
                     fmt::gmtime(std::chrono::system_clock::to_time_t(std::chrono::system_clock::now())));
}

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

// The run's argv for `engine run`: fresh, or --resume of its checkpoint.
std::vector<std::string> run_command(const RunSpec& run, const SweepOptions& options, int threads) {
  std::vector<std::string> argv = {self_executable().string(), "run"};
  if (fs::exists(RunFiles(run.dir).checkpoint())) {
    argv.insert(argv.end(), {"--resume", run.dir.string()});
  } else {
    argv.insert(argv.end(), {run.config.string(), "--seed", std::to_string(run.seed), "--out", options.out.string(),
                             "--overwrite"});
    for (const auto& s : run.sets) argv.insert(argv.end(), {"--set", s});
    argv.insert(argv.end(), {"--set", "experiment.name=" + to_toml(Value(run.name))});
    argv.insert(argv.end(), {"--set", "experiment.label=" + to_toml(Value(run.label))});
  }
  argv.insert(argv.end(), {"--threads", std::to_string(threads)});
  for (const auto& p : options.plugin_paths) argv.insert(argv.end(), {"--plugin-path", p.string()});
  return argv;
}

std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

pid_t spawn(const std::vector<std::string>& argv, const fs::path& log) {
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, args[0], &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) throw RunFailure("cannot start " + argv[0] + ": " + std::strerror(rc));
  return pid;
}

std::string status_of_exit(int status) {
  if (WIFEXITED(status))
    return WEXITSTATUS(status) == 0 ? "done" : fmt::format("failed (exit {})", WEXITSTATUS(status));
  return fmt::format("failed (signal {})", WTERMSIG(status));
}

// Local backend: at most `jobs` runs at a time, each its own process.
int run_local(const std::vector<RunSpec>& runs, const SweepOptions& options, int threads,
              std::vector<Outcome>& outcomes) {
  std::map<pid_t, std::pair<std::size_t, std::chrono::steady_clock::time_point>> running;
  std::size_t next = 0, finished = 0;
  int stop_signal = 0;
  while ((!stop_signal && next < runs.size()) || !running.empty()) {
    while (!stop_signal && next < runs.size() && static_cast<int>(running.size()) < options.jobs) {
      const RunSpec& run = runs[next];
      if (RunFiles(run.dir).finished()) {
        outcomes[next++].status = "skipped (already done)";
        ++finished;
        continue;
      }
      const pid_t pid = spawn(run_command(run, options, threads), run.log);
      running[pid] = {next++, std::chrono::steady_clock::now()};
    }
    int status = 0;
    const pid_t pid = waitpid(-1, &status, WNOHANG);
    if (pid > 0 && running.count(pid)) {
      const auto [index, started] = running[pid];
      running.erase(pid);
      outcomes[index] = {status_of_exit(status),
                         std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count()};
      std::fprintf(stderr, "[%zu/%zu] %s seed %llu: %s (%.1f s)\n", ++finished, runs.size(), runs[index].name.c_str(),
                   static_cast<unsigned long long>(runs[index].seed), outcomes[index].status.c_str(),
                   outcomes[index].seconds);
      continue;
    }
    if (const int s = stop_requested(); s && !stop_signal) {
      stop_signal = s;  // children checkpoint on SIGINT; a restarted sweep resumes them
      for (const auto& [child, _] : running) kill(child, SIGINT);
      std::fprintf(stderr, "sweep: stopping %zu running runs (they checkpoint); start the sweep again to resume\n",
                   running.size());
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return stop_signal;
}

// Whether SLURM still has job `id` (pending, running or completing); nullopt when squeue fails.
std::optional<bool> job_queued(const std::string& id) {
  std::string queue;
  FILE* p = popen("squeue -h -r --me -t PD,R,CG,CF,S,RQ,RS,RH,RF,SI,SO,ST -o %F 2>/dev/null", "r");
  if (p) {
    char buf[256];
    while (std::fgets(buf, sizeof buf, p)) queue += buf;
  }
  if (!p || pclose(p) != 0) return std::nullopt;
  for (std::size_t at = 0; at < queue.size();) {
    const auto end = std::min(queue.find('\n', at), queue.size());
    if (queue.substr(at, end - at) == id) return true;
    at = end + 1;
  }
  return false;
}

// A sweep that died while its job array ran leaves the array running: submitting the unfinished
// runs again would give them two writers.
void refuse_if_still_queued(const fs::path& dir) {
  std::ifstream in(dir / "job_id");
  if (!in) return;
  std::string earlier;
  std::getline(in, earlier);
  if (!earlier.empty() && job_queued(earlier).value_or(true))
    throw BadInput(
        fmt::format("job array {0} of an earlier start of this sweep is still in SLURM's queue (or squeue "
                    "fails); wait for it to finish, or scancel {0}, then start the sweep again",
                    earlier));
}

// Submits one array task per pending run (line i + 1 of tasks.sh); returns the job id.
std::string submit_array(const std::vector<RunSpec>& runs, const std::vector<std::size_t>& pending,
                         const SweepOptions& options, int threads, const fs::path& dir) {
  std::string tasks;
  for (const auto i : pending) {
    std::string line;
    for (const auto& a : run_command(runs[i], options, threads)) line += (line.empty() ? "" : " ") + shell_quote(a);
    tasks += line + " >> " + shell_quote(runs[i].log.string()) + " 2>&1\n";
  }
  write_file_atomic(dir / "tasks.sh", tasks);
  write_file_atomic(
      dir / "job.sh",
      "#!/bin/bash\n# One task of an rle sweep: line SLURM_ARRAY_TASK_ID + 1 of tasks.sh.\nset -euo pipefail\n"
      "eval \"$(sed -n \"$((SLURM_ARRAY_TASK_ID + 1))p\" " +
          shell_quote((dir / "tasks.sh").string()) + ")\"\n");
  const std::string submit = fmt::format(
      "sbatch --parsable --job-name=rle-sweep --array=0-{}%{} --cpus-per-task={} -o {} {}", pending.size() - 1,
      options.jobs, threads, shell_quote((dir / "task_%A_%a.out").string()), shell_quote((dir / "job.sh").string()));
  std::string job_id;
  if (FILE* p = popen(submit.c_str(), "r")) {
    char buf[256];
    while (std::fgets(buf, sizeof buf, p)) job_id += buf;
    if (pclose(p) != 0) job_id.clear();
  }
  job_id.erase(
      std::remove_if(job_id.begin(), job_id.end(), [](char c) { return std::isspace(static_cast<unsigned char>(c)); }),
      job_id.end());
  if (job_id.empty()) throw BadInput("sbatch failed (is SLURM reachable? `" + submit + "`)");
  write_file_atomic(dir / "job_id", job_id + "\n");
  return job_id;
}

// Until the array has left the queue; returns the signal of a stop request (0: none). A failing
// squeue (a controller restart, say) is retried, never taken for "finished".
int wait_for_array(const std::string& job_id) {
  int stop_signal = 0, failures = 0;
  while (true) {
    const auto queued = job_queued(job_id);
    if (!queued) {
      if (++failures > 300)
        throw RunFailure("squeue keeps failing; the runs of job " + job_id + " may still be running");
      std::this_thread::sleep_for(std::chrono::seconds(1));
      continue;
    }
    failures = 0;
    if (!*queued) return stop_signal;
    if (const int s = stop_requested(); s && !stop_signal) {
      // Pending tasks are dropped; running ones get SIGINT in every process, so they checkpoint.
      stop_signal = s;
      std::system(("scancel --state=PENDING " + job_id + " 2>/dev/null").c_str());
      std::system(("scancel --full --signal=INT --state=RUNNING " + job_id + " 2>/dev/null").c_str());
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
}

// SLURM backend: one job array, one task per pending run, then wait for it.
int run_slurm(const std::vector<RunSpec>& runs, const SweepOptions& options, int threads,
              std::vector<Outcome>& outcomes) {
  const fs::path dir = options.out / "slurm";
  fs::create_directories(dir);
  refuse_if_still_queued(dir);
  std::vector<std::size_t> pending;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    if (RunFiles(runs[i].dir).finished()) outcomes[i].status = "skipped (already done)";
    else pending.push_back(i);
  }
  if (pending.empty()) return 0;
  const std::string job_id = submit_array(runs, pending, options, threads, dir);
  std::fprintf(stderr, "sweep: submitted job array %s (%zu tasks)\n", job_id.c_str(), pending.size());
  const auto started = std::chrono::steady_clock::now();
  const int stop_signal = wait_for_array(job_id);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  for (auto i : pending)
    outcomes[i] = {RunFiles(runs[i].dir).finished() ? "done"
                   : stop_signal                    ? "stopped"
                                                    : "failed (see " + runs[i].log.string() + ")",
                   seconds};
  return stop_signal;
}

// A run's summary for the closing table, none where it has no readable one.
std::optional<Summary> summary_of(const RunSpec& run) {
  try {
    return read_summary(RunFiles(run.dir).summary());
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

// A number of the summary as the table prints it, "-" without one.
std::string figure(const std::optional<Summary>& s, double (*number)(const Summary&)) {
  return s ? fmt::format("{:.2f}", number(*s)) : "-";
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
  std::vector<std::string> plugin_hashes;  // "NAME VERSION FILE SHA256" of every component found
};

Expansion expand(const SweepOptions& options, const std::vector<std::vector<std::string>>& points,
                 const std::vector<std::uint64_t>& seeds) {
  Expansion out;
  for (const auto& config : options.configs) {
    for (const auto& point : points) {
      std::vector<std::string> sets = options.sets;
      sets.insert(sets.end(), point.begin(), point.end());
      const auto [registry, plan] = load_setup(config, {sets, std::nullopt}, options.plugin_paths);
      if (out.plugin_hashes.empty())
        for (const auto& c : registry.components())
          out.plugin_hashes.push_back(c.name + " " + c.version + " " +
                                      fs::absolute(c.file).lexically_normal().string() + " " + sha256_file(c.file));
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

// OUT/manifest.json: what the sweep is (configs, sets, grid, seeds, engine and plugins, host,
// backend) and each run's status; written when the sweep starts and again when it ends.
struct Manifest {
  const SweepOptions& options;
  const std::vector<std::uint64_t>& seeds;
  const Expansion& expansion;
  int threads;
  std::string started;

  void write(const std::string& finished, const std::vector<Outcome>& outcomes) const {
    char host[256] = {};
    ::gethostname(host, sizeof host - 1);
    JsonWriter json;
    json.begin_object().field("engine", "rle " RLE_SDK_VERSION).field("fingerprint", RLE_BUILD_FINGERPRINT);
    json.field("backend", options.backend)
        .field("jobs", std::int64_t{options.jobs})
        .field("threads_per_run", std::int64_t{threads});
    json.field("host", std::string(host)).field("started_at", started).field("finished_at", finished);
    json.begin_array("configs");
    for (const auto& c : options.configs) json.field({}, fs::absolute(c).lexically_normal().string());
    json.end_array().begin_array("sets");
    for (const auto& s : options.sets) json.field({}, s);
    json.end_array().begin_array("grid");
    for (const auto& g : options.grids) json.field({}, g);
    json.end_array().begin_array("seeds");
    for (const auto& s : seeds) json.field({}, static_cast<std::int64_t>(s));
    json.end_array().begin_array("plugins");
    for (const auto& p : expansion.plugin_hashes) json.field({}, p);
    json.end_array().begin_array("runs");
    const auto& runs = expansion.runs;
    for (std::size_t i = 0; i < runs.size(); ++i)
      json.begin_object()
          .field("name", runs[i].name)
          .field("seed", static_cast<std::int64_t>(runs[i].seed))
          .field("dir", fs::relative(runs[i].dir, options.out).string())
          .field("status", outcomes[i].status)
          .end_object();
    json.end_array().end_object();
    write_file_atomic(options.out / "manifest.json", json.str());
  }
};

// The closing table on stdout; returns whether any run failed or was not run.
bool print_closing_table(const std::vector<RunSpec>& runs, const std::vector<Outcome>& outcomes) {
  bool failed = false;
  std::printf("%-44s %-11s %-24s %9s %9s %9s %8s\n", "RUN", "SEED", "STATUS", "LAST", "BEST", "EVAL", "WALL s");
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const auto summary = summary_of(runs[i]);
    failed |= outcomes[i].status.rfind("failed", 0) == 0 || outcomes[i].status == "not run";
    std::printf("%-44s %-11llu %-24s %9s %9s %9s %8s\n", runs[i].name.c_str(),
                static_cast<unsigned long long>(runs[i].seed), outcomes[i].status.c_str(),
                figure(summary, [](const Summary& s) { return s.last_return; }).c_str(),
                figure(summary, [](const Summary& s) { return s.best_return; }).c_str(),
                figure(summary, [](const Summary& s) { return s.eval.mean_return; }).c_str(),
                figure(summary, [](const Summary& s) { return s.timing.wall_time_s; }).c_str());
  }
  return failed;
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
  const auto& runs = expansion.runs;
  fs::create_directories(options.out / "logs");
  const int cores = allowed_cores();
  const int threads = std::max(1, cores / options.jobs);

  const Manifest manifest{options, seeds, expansion, threads, now_iso()};
  std::vector<Outcome> outcomes(runs.size(), Outcome{"not run"});
  manifest.write("", outcomes);
  std::fprintf(stderr,
               "sweep: %zu runs (%zu configs x %zu grid points x %zu seeds), %d at a time, %d thread(s) each, %s "
               "backend -> %s\n",
               runs.size(), options.configs.size(), points.size(), seeds.empty() ? std::size_t{1} : seeds.size(),
               options.jobs, threads, options.backend.c_str(), options.out.string().c_str());
  const int stop_signal = options.backend == "local" ? run_local(runs, options, threads, outcomes)
                                                     : run_slurm(runs, options, threads, outcomes);
  manifest.write(now_iso(), outcomes);
  const bool failed = print_closing_table(runs, outcomes);
  if (stop_signal) return 128 + stop_signal;
  return failed ? 1 : 0;
}

}  // namespace rle::engine
