// The SLURM backend of launch(): one job array (sbatch), one task per pending run (line i + 1 of
// OUT/slurm/tasks.sh), waited for with squeue. Its tasks start the engine by its path: a rebuild
// while the array runs reaches the tasks that start after it.
#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <optional>
#include <thread>

#include <fmt/format.h>

#include "errors.hpp"
#include "experiments/launch.hpp"
#include "io/files.hpp"
#include "io/run_files.hpp"
#include "runtime/stop.hpp"

namespace fs = std::filesystem;

namespace rle::engine {
namespace {

std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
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
                         const LaunchOptions& options, int threads, const fs::path& dir) {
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

}  // namespace

int run_slurm(const std::vector<RunSpec>& runs, const LaunchOptions& options, int threads,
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

}  // namespace rle::engine
