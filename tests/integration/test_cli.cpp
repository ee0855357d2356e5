// The real engine binary on real configs: help, listing, validation, bad input, determinism.
#include <doctest/doctest.h>

#include <filesystem>

#include "../support/process.hpp"

namespace fs = std::filesystem;
using rle::test::read_file;
using rle::test::run_engine;
using rle::test::TempDir;

namespace {

const std::string kConfigs = RLE_TEST_CONFIG_DIR;
const std::string kBadPlugins = RLE_TEST_BAD_PLUGIN_DIR;

// A bad input: exit code 2, exactly one line on stderr containing `needle`, nothing written.
void check_bad_input(const std::vector<std::string>& args, const std::string& needle, const std::string& env = "") {
  TempDir out;
  std::vector<std::string> full = args;
  if (args.size() >= 2 && args[0] == "run") full.insert(full.end(), {"--out", out.path().string()});
  const auto r = run_engine(full, env);
  CAPTURE(r.err);
  CHECK(r.code == 2);
  REQUIRE(r.err_lines().size() == 1);
  CHECK(r.err_lines()[0].rfind("error: ", 0) == 0);
  CHECK(r.err_lines()[0].find(needle) != std::string::npos);
  CHECK(fs::is_empty(out.path()));
}

}  // namespace

TEST_CASE("--help on every command, and the version") {
  for (const auto& args : std::vector<std::vector<std::string>>{
           {"--help"}, {"run", "--help"}, {"validate", "--help"}, {"plugins", "--help"}}) {
    const auto r = run_engine(args);
    CHECK(r.code == 0);
    CHECK(r.out.find("usage: engine") == 0);
  }
  const auto v = run_engine({"--version"});
  CHECK(v.code == 0);
  CHECK(v.out.find("rle 0.2.0, SDK 0.2.0, plugin ABI 3 (gcc-12;cxx11abi-1;torch-1.13;sdk-0.2.0)") == 0);
  CHECK(run_engine({}).code == 2);
}

TEST_CASE("the BLAS kernels: the user's OPENBLAS_CORETYPE is kept; unset, AVX-512 CPUs get AVX-512 kernels") {
  const auto chosen = run_engine({"--version"}, "OPENBLAS_CORETYPE=Haswell");
  CAPTURE(chosen.out);
  CHECK(chosen.out.find("\nBLAS: OpenBLAS ") != std::string::npos);  // tools/setup installs OpenBLAS
  CHECK(chosen.out.find("(Haswell kernels)") != std::string::npos);
  const auto detected = run_engine({"--version"}, "unset OPENBLAS_CORETYPE;");
  CAPTURE(detected.out);
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512bw") &&
      __builtin_cpu_supports("avx512vl"))
    CHECK((detected.out.find("(SkylakeX kernels)") != std::string::npos ||
           detected.out.find("(Cooperlake kernels)") != std::string::npos ||
           detected.out.find("(SapphireRapids kernels)") != std::string::npos));
  else MESSAGE("no AVX-512 here: " << detected.out);
}

TEST_CASE("engine plugins lists components and rejected files; --describe shows keys") {
  const auto r = run_engine({"plugins", "--plugin-path", kBadPlugins + "/wrong_abi"});
  CHECK(r.code == 0);
  for (const char* line : {"environment  cartpole", "environment  acrobot", "network      mlp", "replay       uniform",
                           "explorer     epsilon_greedy"})
    CHECK(r.out.find(line) != std::string::npos);
  CHECK(r.out.find("rejected:\n  " + kBadPlugins +
                   "/wrong_abi/rle_wrong_abi.so: plugin ABI version 999, engine expects 3") != std::string::npos);

  const auto d = run_engine({"plugins", "--describe", "uniform"});
  CHECK(d.code == 0);
  CHECK(d.out.find("replay plugin 'uniform' 1.1.0") == 0);
  CHECK(d.out.find("buffer_size = 1000000") != std::string::npos);
  CHECK(d.out.find("(>= 1)") != std::string::npos);
  check_bad_input({"plugins", "--describe", "mpl"}, "unknown plugin 'mpl' (did you mean 'mlp'?)");

  const auto pendulum = run_engine({"plugins", "--describe", "pendulum"});
  CHECK(pendulum.code == 0);
  CHECK(pendulum.out.find("action_bins = 5") != std::string::npos);
  CHECK(pendulum.out.find("bin_mode = \"endpoints\"") != std::string::npos);
  CHECK(pendulum.out.find("(one of endpoints, centers)") != std::string::npos);
}

TEST_CASE("a plugin written against SDK 0.1, its kinds named RLE_KIND_*, builds and loads as what it names") {
  const auto r = run_engine({"plugins", "--plugin-path", kBadPlugins + "/sdk01_kinds"});
  CHECK(r.code == 0);
  CHECK(r.out.find("environment  sdk01_still") != std::string::npos);
  CHECK(r.out.find("explorer     sdk01_first") != std::string::npos);
  CHECK(r.out.find("rejected:") == std::string::npos);
}

TEST_CASE("engine validate accepts every shipped config, engine study --dry-run every shipped study") {
  for (const auto& entry : fs::recursive_directory_iterator(kConfigs)) {
    if (entry.path().extension() != ".toml") continue;
    CAPTURE(entry.path());
    if (entry.path().parent_path().filename() == "studies") {
      const auto r = run_engine({"study", entry.path().string(), "--dry-run"});
      CHECK(r.code == 0);
      CHECK(r.err.find(": ok: ") != std::string::npos);
      continue;
    }
    const auto r = run_engine({"validate", entry.path().string()});
    CHECK(r.code == 0);
    CHECK(r.err.find(": ok: ") != std::string::npos);
    CHECK(r.out.empty());
  }
}

TEST_CASE("engine validate --print writes the resolved config alone: saved, it validates and runs as it is") {
  TempDir dir;
  const auto printed = run_engine({"validate", kConfigs + "/dqn_acrobot.toml", "--print", "--set", "agent.gamma=0.5"});
  REQUIRE(printed.code == 0);
  CHECK(printed.err.find("dqn_acrobot.toml: ok: env acrobot") != std::string::npos);  // the status, on stderr
  CHECK(printed.out.find(": ok: ") == std::string::npos);
  CHECK(printed.out.find("gamma = 0.5\n") != std::string::npos);
  const auto saved = dir.write("resolved.toml", printed.out).string();
  const auto again = run_engine({"validate", saved, "--print"});
  CAPTURE(again.err);
  REQUIRE(again.code == 0);
  // The same config, but for the first line, which names the file it was resolved from.
  CHECK(again.out.substr(again.out.find('\n')) == printed.out.substr(printed.out.find('\n')));
}

TEST_CASE("bad input: one line naming the file, key or plugin, exit code 2, nothing written") {
  TempDir dir;
  const std::string base = kConfigs + "/dqn_cartpole.toml";
  auto config = [&](const std::string& name, const std::string& body) { return dir.write(name, body).string(); };

  const auto malformed = config("malformed.toml", "[agent]\nbatch_size = \n");
  check_bad_input({"run", malformed}, malformed + ":2:");
  check_bad_input({"run", (dir / "missing.toml").string()}, "missing.toml: no such config file");
  check_bad_input(
      {"run", config("plugin.toml", "[env]\nplugin = \"cartpol\"\n")},
      "unknown environment plugin 'cartpol' (did you mean 'cartpole'?); available: acrobot, cartpole, lunar_lander, "
      "mountain_car, mountain_car_continuous, pendulum");
  check_bad_input({"run", base, "--set", "env.plugin=pendulum", "--set", "env.action_bins=1"},
                  "env.action_bins = 1 is out of range: must be >= 2");
  check_bad_input({"run", config("net.toml", "[env]\nplugin = \"cartpole\"\n[network]\nplugin = \"mpl\"\n")},
                  "unknown network plugin 'mpl' (did you mean 'mlp'?)");

  // Unknown keys, in every kind of table.
  check_bad_input({"run", base, "--set", "agent.batch_sise=3"},
                  "unknown key agent.batch_sise (did you mean 'batch_size'?)");
  check_bad_input({"run", base, "--set", "experiment.total_timestep=3"}, "(did you mean 'total_timesteps'?)");
  check_bad_input({"run", base, "--set", "replay.buffer_sise=3"},
                  "unknown key replay.buffer_sise for replay plugin 'uniform' (did you mean 'buffer_size'?)");
  check_bad_input({"run", base, "--set", "explorer.exploration_fractoin=0.1"},
                  "(did you mean 'exploration_fraction'?)");
  check_bad_input({"run", base, "--set", "network.hiden_sizes=[3]"}, "(did you mean 'hidden_sizes'?)");
  check_bad_input({"run", config("table.toml", "[agnet]\ngamma = 0.5\n")},
                  "unknown table [agnet] (did you mean 'agent'?)");

  // A run name is one directory below --out, never a path out of it.
  check_bad_input({"run", base, "--set", "experiment.name=\"../escape\""},
                  "experiment.name \"../escape\" must be a plain directory name");
  check_bad_input({"run", base, "--set", "experiment.name=\"..\""}, "must be a plain directory name");
  check_bad_input({"run", base, "--set", "experiment.name=\"/tmp/x\""}, "must be a plain directory name");

  // Wrong types and out-of-range values.
  check_bad_input({"run", base, "--set", "agent.batch_size=\"64\""},
                  "agent.batch_size must be an integer, got a string \"64\"");
  check_bad_input({"run", base, "--set", "agent.batch_size=0"}, "agent.batch_size = 0 is out of range: must be >= 1");
  check_bad_input({"run", base, "--set", "agent.gamma=1.5"}, "agent.gamma = 1.5 is out of range: must be in [0, 1]");
  check_bad_input({"run", base, "--set", "experiment.total_timesteps=-5"}, "must be >= 1");
  check_bad_input({"run", base, "--set", "agent.learning_starts=-1"}, "agent.learning_starts = -1 is out of range");
  check_bad_input({"run", base, "--set", "env.max_episode_steps=-1"}, "env.max_episode_steps = -1 is out of range");
  check_bad_input({"run", base, "--set", "network.hidden_sizes=[64, 0]"},
                  "network.hidden_sizes = [64, 0] is out of range");
  const auto typed = config("typed.toml", "[env]\nplugin = \"cartpole\"\n[agent]\nlearning_rate = \"fast\"\n");
  check_bad_input({"run", typed}, typed + ":4:17: agent.learning_rate must be a number");

  // Plugin files that are not usable plugins.
  for (const auto& [dirname, reason] : std::vector<std::pair<std::string, std::string>>{
           {"wrong_abi", "plugin ABI version 999, engine expects 3"},
           {"wrong_fingerprint", "build fingerprint 'gcc-0;cxx11abi-0;torch-0.0;sdk-0.0.0', engine expects"},
           {"no_entry", "not an rle plugin (no rle_plugin_manifest entry point)"}}) {
    check_bad_input({"run", base, "--plugin-path", kBadPlugins + "/" + dirname},
                    "rle_" + dirname + ".so' rejected: " + reason);
    check_bad_input({"validate", base}, reason, "RLE_PLUGIN_PATH=" + kBadPlugins + "/" + dirname);
  }
  // A component whose keys() throws, a std::exception or a value of another type: one line naming it
  // wherever its keys are read (binding a config, describing it, checking it).
  const std::string keys_throw = kBadPlugins + "/keys_throw";
  for (const auto& [plugin, reason] : std::vector<std::pair<std::string, std::string>>{
           {"keys_throw_error", "keys() failed: keys are not for today"},
           {"keys_throw_int", "keys() failed: it threw something that is not a std::exception"}}) {
    const auto throwing = config(plugin + ".toml", "extends = \"" + base + "\"\n[env]\nplugin = \"" + plugin + "\"\n");
    const std::string line = "environment plugin '" + plugin + "' " + reason;
    check_bad_input({"run", throwing, "--plugin-path", keys_throw}, line);
    check_bad_input({"validate", throwing, "--plugin-path", keys_throw}, line);
    check_bad_input({"plugins", "--plugin-path", keys_throw, "--describe", plugin}, line);
    check_bad_input({"check", plugin, "--plugin-path", keys_throw}, line);
  }
  dir.write("junk/junk.so", "not a shared library");
  check_bad_input({"run", base, "--plugin-path", (dir / "junk").string()}, "junk.so' rejected: cannot be loaded: ");
  check_bad_input({"run", base, "--plugin-path", (dir / "nowhere").string()}, "plugin path '");

  // The command line itself.
  check_bad_input({"run", base, "--seeed", "3"}, "unknown option '--seeed' (did you mean '--seed'?)");
  check_bad_input({"run", base, "--seed", "x"}, "--seed must be an integer >= 0, got 'x'");
  check_bad_input({"run", base, "--threads", "0"}, "--threads must be an integer >= 1");
  check_bad_input({"run", base, "--set", "gamma"}, "--set gamma: expected table.key=value");
  check_bad_input({"run"}, "expected one CONFIG file");
  check_bad_input({"rn"}, "unknown command 'rn' (did you mean 'run'?)");
}

TEST_CASE("an existing run directory is never overwritten by accident") {
  TempDir out;
  const std::vector<std::string> args = {
      "run",   kConfigs + "/dqn_cartpole.toml",  "--out", out.path().string(),
      "--set", "experiment.total_timesteps=200", "--set", "experiment.eval_episodes=1"};
  REQUIRE(run_engine(args).code == 0);
  const auto summary = out.path() / "dqn_cartpole" / "seed_1693526400" / "summary.json";
  const std::string before = read_file(summary);
  const auto again = run_engine(args);
  CHECK(again.code == 2);
  CHECK(again.err.find("already exists (use --overwrite or another --out)") != std::string::npos);
  CHECK(read_file(summary) == before);
  auto overwrite = args;
  overwrite.push_back("--overwrite");
  CHECK(run_engine(overwrite).code == 0);
}
