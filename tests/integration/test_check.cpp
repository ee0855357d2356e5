// engine check through the real binary: every shipped plugin passes, each contract the test
// plugins break is one FAIL line with the reason, bad input is exit 2.
#include <doctest/doctest.h>

#include <filesystem>

#include "../support/process.hpp"

namespace fs = std::filesystem;
using rle::test::Result;
using rle::test::run_engine;

namespace {

const std::string kHostile = RLE_TEST_HOSTILE_PLUGIN_DIR;

Result check(std::vector<std::string> args) {
  args.insert(args.begin(), "check");
  return run_engine(args);
}

}  // namespace

TEST_CASE("every shipped plugin passes engine check") {
  int files = 0;
  for (const auto& entry : fs::directory_iterator(RLE_TEST_PLUGIN_DIR)) {
    if (entry.path().extension() != ".so") continue;
    CAPTURE(entry.path());
    std::vector<std::string> args{entry.path().string()};
    if (entry.path().filename() == "rle_python.so")  // it hosts a Python object: the tests' CartPole
      args.insert(args.end(), {"--set", "env.entry_point=cartpole_port:CartPole", "--set",
                               "env.python_path=" + std::string(RLE_TEST_PYTHON_DIR)});
    const Result r = check(args);
    CAPTURE(r.out);
    CAPTURE(r.err);
    CHECK(r.code == 0);
    CHECK(r.out.find("  FAIL  ") == std::string::npos);
    CHECK(r.out.find(" 0 failed\n") != std::string::npos);
    ++files;
  }
  CHECK(files >= 12);
  // With a config: its tables build the component and give the context (Acrobot's 6 values, 3 actions).
  const Result tqn = check({"tqn", "--config", std::string(RLE_TEST_CONFIG_DIR) + "/tqn_acrobot.toml", "--set",
                            "network.dueling=true", "--set", "network.noisy=true"});
  CAPTURE(tqn.out);
  CHECK(tqn.code == 0);
  CHECK(tqn.out.find("for 6 observation values and 3 actions") != std::string::npos);
}

TEST_CASE("engine check fails each broken contract with one line naming it") {
  struct Broken {
    const char* table;
    const char* mode;
    const char* line;  // the FAIL line's start
  };
  const Broken broken[] = {
      {"env", "nondeterministic",
       "  FAIL  same seed and actions, same episode: two environments given reset(seed=12345) and the same actions "
       "differ in episode 0"},
      {"env", "out_of_bounds",
       "  FAIL  observations: 6 values outside the declared bounds, first observation[1] = 3 outside [-1, 1]"},
      {"env", "wrong_size",
       "  FAIL  observations: environment plugin 'hostile_env' step() returned 3 observation values, its spec says 4"},
      {"env", "unseeded_reset", "  FAIL  reset() after reset(seed): reset() after reset(seed) does not give"},
      {"env", "bad_bounds", "  FAIL  spec: environment plugin 'hostile_env' has an unusable spec: observation low"},
      {"network", "wrong_shape",
       "  FAIL  output shape: network plugin 'hostile_net' forward() maps 1 observations to [1, 3], expected [1, 2]"},
      {"network", "act_disagrees", "  FAIL  act() agrees with forward(): act() differs from forward() by"},
      {"replay", "half_batch",
       "  FAIL  batches: replay plugin 'hostile_replay' sample() returned a batch with size 0, asked for 1"},
      {"replay", "forgets", "  FAIL  save / load: size() is 150 after load(), 300 saved"},
      {"explorer", "out_of_range",
       "  FAIL  actions in range: explorer plugin 'hostile_explorer' act() chose action 2, not in [0, 2)"},
  };
  for (const auto& b : broken) {
    const std::string table = b.table;
    const std::string name = table == "env" ? "hostile_env" : table == "network" ? "hostile_net" : "hostile_" + table;
    CAPTURE(b.mode);
    const Result r = check({name, "--plugin-path", kHostile, "--set", table + ".mode=" + b.mode});
    CAPTURE(r.out);
    CAPTURE(r.err);
    CHECK(r.code == 1);
    CHECK(r.out.find(std::string("\n") + b.line) != std::string::npos);
    CHECK(r.out.find(" failed\n") != std::string::npos);
    CHECK(r.err.empty());
  }
  // A third-party environment whose spec says its observations may leave their box is treated as
  // LunarLander is: a warning.
  const Result declared = check(
      {"hostile_env", "--plugin-path", kHostile, "--set", "env.mode=out_of_bounds", "--set", "env.may_leave_box=true"});
  CAPTURE(declared.out);
  CHECK(declared.code == 0);
  CHECK(declared.out.find("\n  WARN  observations: 6 values outside the declared bounds, first observation[1] = 3 "
                          "outside [-1, 1] in episode 0 step 5 (its spec says they may leave them)") !=
        std::string::npos);
  // A plugin file: every component in it, each with its own summary.
  const Result all = check({kHostile + "/rle_hostile.so"});
  CAPTURE(all.out);
  CHECK(all.code == 1);  // hostile_net's default mode has the wrong output shape
  for (const char* who : {"environment plugin 'hostile_env': ", "network plugin 'hostile_net': ",
                          "replay plugin 'hostile_replay': ", "explorer plugin 'hostile_explorer': "})
    CHECK(all.out.find(who) != std::string::npos);
}

TEST_CASE("engine check: bad input is one line and exit 2") {
  auto refused = [](const std::vector<std::string>& args, const std::string& needle) {
    const Result r = check(args);
    CAPTURE(r.err);
    CHECK(r.code == 2);
    CHECK(r.err.find(needle) != std::string::npos);
    CHECK(r.err_lines().size() == 1);
  };
  refused({"cartpol"}, "unknown plugin 'cartpol' (did you mean 'cartpole'?)");
  refused({"cartpole", "--set", "env.lenght=3"}, "unknown key env.lenght for environment plugin 'cartpole'");
  refused({"hostile_env", "--plugin-path", kHostile, "--set", "env.mode=bogus"}, "env.mode");
  refused({"mlp", "--config", "/nonexistent/config.toml"}, "/nonexistent/config.toml");
  refused({}, "engine check: expected one NAME or plugin FILE");
}
