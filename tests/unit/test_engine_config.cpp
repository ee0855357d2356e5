// Config files: extends, overrides, origins of errors; plugin loading and its rejections.
#include <doctest/doctest.h>

#include <functional>

#include "../support/plugins.hpp"
#include "../support/temp_dir.hpp"
#include "rle/environment.hpp"
#include "rle/error.hpp"
#include "setup/config.hpp"

using namespace rle;
using namespace rle::engine;
using rle::test::TempDir;

namespace {

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

const char* kBase = R"(
[experiment]
seed = 5
total_timesteps = 1000

[env]
plugin = "cartpole"

[agent]
batch_size = 16
gamma = 0.9
)";

}  // namespace

TEST_CASE("extends merges key by key, the extending file winning") {
  TempDir dir;
  dir.write("base.toml", kBase);
  auto child = dir.write("sub/child.toml", "extends = \"../base.toml\"\n[agent]\nbatch_size = 64\n");
  RawConfig raw = load_config(child);
  CHECK(std::get<std::int64_t>(raw.tables["agent"]["batch_size"].value) == 64);
  CHECK(std::get<double>(raw.tables["agent"]["gamma"].value) == 0.9);
  CHECK(std::get<std::int64_t>(raw.tables["experiment"]["seed"].value) == 5);
  CHECK(raw.tables["agent"]["batch_size"].origin == child.string() + ":3:14");

  Plan plan = resolve(raw, test::registry());
  CHECK(plan.name() == "child");
  CHECK(plan.agent.get_int("batch_size") == 64);
  CHECK(plan.agent.get_double("learning_rate") == 1e-4);  // a default
  CHECK(plan.network.component->name == "mlp");           // the default network
}

TEST_CASE("the engine's own tables fill their structs: each key its member, defaults included") {
  TempDir dir;
  RawConfig raw = load_config(dir.write("c.toml", kBase));
  for (const char* set :
       {"agent.learning_rate=0.25", "agent.adam_eps=0.5", "agent.tau=0.75", "agent.train_freq=7",
        "agent.gradient_steps=-1", "agent.learning_starts=9", "agent.target_update_interval=11",
        "agent.max_grad_norm=3.5", "agent.loss=huber", "agent.double_q=false", "agent.bootstrap_on_truncation=false",
        "agent.skip_nonfinite_updates=true", "agent.fast_act=false", "experiment.eval_episodes=3",
        "experiment.progress_interval=2.5", "experiment.checkpoint_interval=13", "env.max_episode_steps=17"})
    apply_override(raw, set);
  const Plan plan = resolve(raw, test::registry());
  const AgentConfig a = plan.agent_config();
  CHECK(a.learning_rate == 0.25);
  CHECK(a.adam_eps == 0.5);
  CHECK(a.batch_size == 16);
  CHECK(a.gamma == 0.9);
  CHECK(a.tau == 0.75);
  CHECK(a.train_freq == 7);
  CHECK(a.gradient_steps == -1);
  CHECK(a.learning_starts == 9);
  CHECK(a.target_update_interval == 11);
  CHECK(a.max_grad_norm == 3.5);
  CHECK(a.huber());
  CHECK_FALSE(a.double_q);
  CHECK_FALSE(a.bootstrap_on_truncation);
  CHECK(a.skip_nonfinite_updates);
  CHECK_FALSE(a.fast_act);
  CHECK(a.eval_mode);  // the default
  const ExperimentConfig e = plan.experiment_config();
  CHECK(e.name.empty());
  CHECK(e.seed == 5);
  CHECK(e.total_timesteps == 1000);
  CHECK(e.eval_episodes == 3);
  CHECK(e.progress_interval == 2.5);
  CHECK(e.checkpoint_interval == 13);
  CHECK(plan.name() == "c");
  EnvSpec spec;
  spec.max_episode_steps = 500;
  CHECK(plan.time_limit(spec) == 17);
  // Written back, a table is the view it was read from: every key, in declaration order.
  CHECK(agent_table().values(a) == plan.agent.values());
  CHECK(experiment_table().values(e) == plan.experiment.values());
}

TEST_CASE("--set parses TOML values, and bare words as strings") {
  TempDir dir;
  RawConfig raw = load_config(dir.write("c.toml", kBase));
  apply_override(raw, "agent.gamma=0.5");
  apply_override(raw, "network.hidden_sizes=[8, 8]");
  apply_override(raw, "env.plugin=acrobot");
  apply_override(raw, "agent.loss=\"huber\"");
  Plan plan = resolve(raw, test::registry());
  CHECK(plan.agent.get_double("gamma") == 0.5);
  CHECK(plan.network.config.get_ints("hidden_sizes") == IntList{8, 8});
  CHECK(plan.env.component->name == "acrobot");
  CHECK(plan.agent.get_string("loss") == "huber");
  CHECK(message_of([&] { apply_override(raw, "gamma=0.5"); }) == "--set gamma=0.5: expected table.key=value");
  CHECK(message_of([&] { apply_override(raw, "agnet.gamma=0.5"); }) ==
        "--set agnet.gamma=0.5: unknown table [agnet] (did you mean 'agent'?)");
  CHECK(message_of([&] { apply_override(raw, "experiment.name=caf\xe9"); }) ==
        "--set: the assignment is not valid UTF-8");
  // A table is its JSON text, a string for a string key (the python environment's kwargs).
  apply_override(raw, "experiment.name={a = 1, b = [2.5, \"x\"], c = {d = true}}");
  CHECK(resolve(raw, test::registry()).experiment.get_string("name") == R"({"a":1,"b":[2.5,"x"],"c":{"d":true}})");
  apply_override(raw, "experiment.name=caf\xc3\xa9");  // café, well-formed
  apply_override(raw, "agent.batch_size=0");
  CHECK(message_of([&] { resolve(raw, test::registry()); }) ==
        "--set agent.batch_size=0: agent.batch_size = 0 is out of range: must be >= 1");
}

TEST_CASE("errors name the file, line and column") {
  TempDir dir;
  auto bad_syntax = dir.write("syntax.toml", "[agent]\nbatch_size = = 3\n");
  CHECK(message_of([&] { load_config(bad_syntax); }).rfind(bad_syntax.string() + ":2:", 0) == 0);

  auto missing = dir / "missing.toml";
  CHECK(message_of([&] { load_config(missing); }) == missing.string() + ": no such config file");

  auto unknown_table = dir.write("t.toml", std::string(kBase) + "[agnet]\nx = 1\n");
  CHECK(message_of([&] { load_config(unknown_table); }) ==
        unknown_table.string() + ":12:1: unknown table [agnet] (did you mean 'agent'?)");

  auto unknown_key = dir.write("k.toml", std::string(kBase) + "batch_sise = 3\n");
  CHECK(message_of([&] { resolve(load_config(unknown_key), test::registry()); }) ==
        unknown_key.string() + ":12:14: unknown key agent.batch_sise (did you mean 'batch_size'?)");

  auto env_key = dir.write("e.toml", "[env]\nplugin = \"cartpole\"\nmax_episode_step = 10\n");
  CHECK(message_of([&] { resolve(load_config(env_key), test::registry()); }) ==
        env_key.string() +
            ":3:20: unknown key env.max_episode_step for environment plugin 'cartpole' (did you mean "
            "'max_episode_steps'?)");

  auto plugin = dir.write("p.toml", "[env]\nplugin = \"cartpol\"\n");
  // The list goes on with python where the tree builds it (RLE_PYTHON).
  CHECK(
      message_of([&] { resolve(load_config(plugin), test::registry()); })
          .starts_with(plugin.string() +
                       ":2:10: env.plugin: unknown environment plugin 'cartpol' (did you mean 'cartpole'?); "
                       "available: acrobot, cartpole, lunar_lander, mountain_car, mountain_car_continuous, pendulum"));

  auto no_env = dir.write("n.toml", "[agent]\ngamma = 0.5\n");
  CHECK(message_of([&] { resolve(load_config(no_env), test::registry()); }) ==
        no_env.string() + ": [env] needs plugin = \"...\" (an environment plugin)");

  auto cycle = dir.write("cycle.toml", "extends = \"cycle.toml\"\n");
  CHECK(message_of([&] { load_config(cycle); }) == cycle.string() + ": 'extends' forms a cycle");

  auto floats = dir.write("f.toml", "[network]\nhidden_sizes = [1.5]\n");
  CHECK(message_of([&] { load_config(floats); }) ==
        floats.string() + ":2:16: network.hidden_sizes: only lists of integers are supported");
}

// toml++ 3.3.0 reached __builtin_unreachable() testing these for whitespace; the engine compiles a
// copy patched as upstream's (engine/CMakeLists.txt), which tools/sanitize's UBSan checks here.
TEST_CASE("a code point in U+FB26..U+FEFE where whitespace may be is a parse error naming the place") {
  TempDir dir;
  for (const std::string point : {"\xEF\xAC\xA6", "\xEF\xBB\xBB", "\xEF\xBB\xBE"}) {  // U+FB26, U+FEFB, U+FEFE
    CAPTURE(point);
    for (const std::string& text :
         {point + "[agent]\n", "[agent]" + point + "\ngamma = 0.5\n", "[agent]\ngamma =" + point + " 0.5\n"}) {
      auto file = dir.write("u.toml", text);
      CHECK(message_of([&] { load_config(file); }).rfind(file.string() + ":", 0) == 0);
    }
  }
}

TEST_CASE("the resolved config is a loadable config that resolves to the same values") {
  TempDir dir;
  RawConfig raw = load_config(dir.write("c.toml", kBase));
  Plan plan = resolve(raw, test::registry());
  auto resolved = dir.write("resolved.toml", plan.to_toml(500));
  Plan again = resolve(load_config(resolved), test::registry());
  CHECK(again.to_toml(500).substr(again.to_toml(500).find('\n')) ==
        plan.to_toml(500).substr(plan.to_toml(500).find('\n')));
  CHECK(again.env_engine.get_int("max_episode_steps") == 500);
}

TEST_CASE("plugin files are rejected with the reason: ABI, fingerprint, entry point, not a library") {
  const std::string dir = RLE_TEST_BAD_PLUGIN_DIR;
  auto reason = [](const std::filesystem::path& path) {
    Registry r({path});
    REQUIRE(r.rejected().size() == 1);
    CHECK(r.components().empty());
    return r.rejected().front().reason;
  };
  CHECK(reason(dir + "/wrong_abi") == "plugin ABI version 999, engine expects 3");
  CHECK(reason(dir + "/wrong_fingerprint") ==
        "build fingerprint 'gcc-0;cxx11abi-0;torch-0.0;sdk-0.0.0', engine expects '" RLE_BUILD_FINGERPRINT "'");
  CHECK(reason(dir + "/no_entry") == "not an rle plugin (no rle_plugin_manifest entry point)");

  TempDir tmp;
  tmp.write("garbage.so", "this is not an ELF file\n");
  CHECK(reason(tmp.path()).rfind("cannot be loaded: ", 0) == 0);
  CHECK_THROWS_WITH(Registry({tmp.path()}).require_no_rejected(),
                    doctest::Contains(((tmp.path() / "garbage.so").string() + "' rejected: cannot be loaded").c_str()));
  CHECK_THROWS_WITH(Registry({tmp / "nope"}), doctest::Contains("does not exist"));
}

TEST_CASE("a name provided by two files is reported with both") {
  TempDir tmp;
  std::filesystem::copy_file(std::string(RLE_TEST_PLUGIN_DIR) + "/rle_cartpole.so", tmp / "copy_of_cartpole.so");
  Registry r({tmp.path(), RLE_TEST_PLUGIN_DIR});
  CHECK_THROWS_WITH(r.find(Kind::environment, "cartpole"),
                    doctest::Contains("environment plugin 'cartpole' is provided by two files: "));
}
