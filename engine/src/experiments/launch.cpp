#include "experiments/launch.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <map>
#include <optional>
#include <thread>

#include <fmt/chrono.h>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "errors.hpp"
#include "io/files.hpp"
#include "io/json.hpp"
#include "io/run_files.hpp"
#include "io/run_lock.hpp"
#include "io/sha256.hpp"
#include "runtime/stop.hpp"
#include "runtime/threads.hpp"
#include "setup/config.hpp"
#include "setup/registry.hpp"

extern char** environ;
namespace fs = std::filesystem;

namespace rle::engine {
namespace {

std::string now_iso() {
  return fmt::format("{:%Y-%m-%dT%H:%M:%SZ}",
                     fmt::gmtime(std::chrono::system_clock::to_time_t(std::chrono::system_clock::now())));
}

// This engine's binary, held open for the whole launch: its runs start the binary the launch started
// with, through /proc/PID/fd/N, even if a rebuild replaces the file meanwhile.
struct SelfExecutable {
  SelfExecutable() : path(fs::read_symlink("/proc/self/exe")), fd(::open("/proc/self/exe", O_RDONLY | O_CLOEXEC)) {
    if (fd < 0) throw RunFailure("cannot open the engine's own binary " + path.string() + ": " + std::strerror(errno));
  }
  ~SelfExecutable() { ::close(fd); }
  SelfExecutable(const SelfExecutable&) = delete;
  SelfExecutable& operator=(const SelfExecutable&) = delete;
  std::string spawnable() const { return fmt::format("/proc/{}/fd/{}", ::getpid(), fd); }
  fs::path path;
  int fd;
};

const SelfExecutable& self() {
  static const SelfExecutable executable;
  return executable;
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
  const std::string program = self().spawnable();
  const int rc = posix_spawn(&pid, program.c_str(), &actions, nullptr, args.data(), environ);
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
int run_local(const std::vector<RunSpec>& runs, const LaunchOptions& options, int threads,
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
      if (const auto holder = RunLock::holder(run.dir)) {
        outcomes[next].status = fmt::format("skipped (process {} writes it)", *holder);
        std::fprintf(stderr, "[%zu/%zu] %s seed %llu: %s\n", ++finished, runs.size(), run.name.c_str(),
                     static_cast<unsigned long long>(run.seed), outcomes[next++].status.c_str());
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
      stop_signal = s;  // children checkpoint on SIGINT; a restarted launch resumes them
      for (const auto& [child, _] : running) kill(child, SIGINT);
      std::fprintf(stderr, "sweep: stopping %zu running runs (they checkpoint); start the sweep again to resume\n",
                   running.size());
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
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

// OUT/manifest.json: what the launch is (its command, configs, sets, grid, seeds, engine and
// plugins, host, backend), when it ran (the first start, the last finish, and each start's own
// times) and each run's status; written when the launch starts and again when it ends.
struct Manifest {
  const LaunchOptions& options;
  const ManifestHeader& header;
  const std::vector<RunSpec>& runs;
  int threads;
  std::vector<std::pair<std::string, std::string>> starts;  // earlier starts, then this one

  void write(const std::vector<Outcome>& outcomes) const {
    char host[256] = {};
    ::gethostname(host, sizeof host - 1);
    JsonWriter json;
    json.begin_object()
        .field("command", header.command)
        .field("engine", "rle " RLE_SDK_VERSION)
        .field("fingerprint", RLE_BUILD_FINGERPRINT);
    json.field("backend", options.backend)
        .field("jobs", std::int64_t{options.jobs})
        .field("threads_per_run", std::int64_t{threads});
    json.field("host", std::string(host))
        .field("started_at", starts.front().first)
        .field("finished_at", starts.back().second);
    json.begin_array("starts");
    for (const auto& [started, finished] : starts)
      json.begin_object().field("started_at", started).field("finished_at", finished).end_object();
    json.end_array().begin_array("configs");
    for (const auto& c : header.configs) json.field({}, fs::absolute(c).lexically_normal().string());
    json.end_array().begin_array("sets");
    for (const auto& s : header.sets) json.field({}, s);
    json.end_array().begin_array("grid");
    for (const auto& g : header.grid) json.field({}, g);
    json.end_array().begin_array("seeds");
    for (const auto& s : header.seeds) json.field({}, static_cast<std::int64_t>(s));
    json.end_array().begin_array("plugins");
    for (const auto& p : header.plugin_hashes) json.field({}, p);
    json.end_array().begin_array("runs");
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
    // A run another process writes is not done either.
    failed |= outcomes[i].status.rfind("failed", 0) == 0 || outcomes[i].status == "not run" ||
              outcomes[i].status.rfind("skipped (process", 0) == 0;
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

std::vector<std::pair<std::string, std::string>> read_manifest_starts(const fs::path& manifest) {
  std::vector<std::pair<std::string, std::string>> starts;
  if (!fs::exists(manifest)) return starts;
  const std::string source = manifest.string();
  const Json json = parse_json(read_file(manifest), source);
  read_json(source, [&] {
    if (json.contains("starts"))
      for (const auto& s : json.at("starts"))
        starts.emplace_back(s.at("started_at").get<std::string>(), s.at("finished_at").get<std::string>());
    else  // a manifest of an engine before the list of starts
      starts.emplace_back(json.at("started_at").get<std::string>(), json.value("finished_at", std::string()));
  });
  return starts;
}

std::vector<std::string> plugin_hashes(const Registry& registry) {
  std::vector<std::string> out;
  for (const auto& c : registry.components())
    out.push_back(c.name + " " + c.version + " " + fs::absolute(c.file).lexically_normal().string() + " " +
                  sha256_file(c.file));
  return out;
}

std::vector<std::string> run_command(const RunSpec& run, const LaunchOptions& options, int threads) {
  std::vector<std::string> argv = {self().path.string(), "run"};
  if (fs::exists(RunFiles(run.dir).checkpoint())) {
    argv.insert(argv.end(), {"--resume", run.dir.string()});
  } else {
    argv.insert(argv.end(), {run.config.string(), "--seed", std::to_string(run.seed), "--out",
                             run.dir.parent_path().parent_path().string(), "--overwrite"});
    for (const auto& s : run.sets) argv.insert(argv.end(), {"--set", s});
    argv.insert(argv.end(), {"--set", "experiment.name=" + to_toml(Value(run.name))});
    argv.insert(argv.end(), {"--set", "experiment.label=" + to_toml(Value(run.label))});
  }
  argv.insert(argv.end(), {"--threads", std::to_string(threads)});
  for (const auto& p : options.plugin_paths) argv.insert(argv.end(), {"--plugin-path", p.string()});
  return argv;
}

Outcome run_one(const RunSpec& run, const LaunchOptions& options, int threads) {
  const auto started = std::chrono::steady_clock::now();
  fs::create_directories(run.log.parent_path());
  const pid_t pid = spawn(run_command(run, options, threads), run.log);
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  return {status_of_exit(status), std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count()};
}

int launch(const std::vector<RunSpec>& runs, const LaunchOptions& options, const ManifestHeader& header) {
  if (options.jobs < 1) throw BadInput("--jobs must be >= 1");
  if (options.backend != "local" && options.backend != "slurm")
    throw BadInput("--backend " + options.backend + ": expected local or slurm");
  self();  // the binary every run starts, opened before any run
  fs::create_directories(options.out / "logs");
  const int threads = options.threads > 0 ? options.threads : std::max(1, allowed_cores() / options.jobs);
  Manifest manifest{options, header, runs, threads, read_manifest_starts(options.out / "manifest.json")};
  manifest.starts.emplace_back(now_iso(), "");
  std::vector<Outcome> outcomes(runs.size(), Outcome{"not run"});
  manifest.write(outcomes);
  const int stop_signal = options.backend == "local" ? run_local(runs, options, threads, outcomes)
                                                     : run_slurm(runs, options, threads, outcomes);
  manifest.starts.back().second = now_iso();
  manifest.write(outcomes);
  const bool failed = print_closing_table(runs, outcomes);
  if (stop_signal) return 128 + stop_signal;
  return failed ? 1 : 0;
}

}  // namespace rle::engine
