// Declared keys and the ConfigView that binds a table against them.
#include <doctest/doctest.h>

#include <cmath>

#include "rle/config.hpp"
#include "rle/error.hpp"

using namespace rle;

namespace {

Keys keys() {
  return {Key("batch_size", std::int64_t{32}, "batch").min(1),
          Key("gamma", 0.99, "discount").min(0).max(1),
          Key("lr", 1e-3, "step").greater_than(0),
          Key("loss", std::string("mse"), "loss").one_of({"mse", "huber"}),
          Key("double_q", true, "double"),
          Key("hidden_sizes", IntList{256, 256}, "widths").min(1)};
}

std::string error_of(const std::map<std::string, Value>& given) {
  try {
    ConfigView view("agent", keys(), given);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("defaults fill undeclared values and typed getters read them") {
  ConfigView view("agent", keys(), {{"batch_size", std::int64_t{64}}});
  CHECK(view.get_int("batch_size") == 64);
  CHECK(view.get_double("gamma") == 0.99);
  CHECK(view.get_string("loss") == "mse");
  CHECK(view.get_bool("double_q"));
  CHECK(view.get_ints("hidden_sizes") == IntList{256, 256});
  CHECK(view.values().size() == keys().size());
}

TEST_CASE("an integer is accepted for a real key") {
  ConfigView view("agent", keys(), {{"gamma", std::int64_t{1}}});
  CHECK(view.get_double("gamma") == 1.0);
}

TEST_CASE("unknown keys, wrong types and out-of-range values are rejected with the key named") {
  CHECK(error_of({{"batch_sise", std::int64_t{1}}}) == "unknown key agent.batch_sise (did you mean 'batch_size'?)");
  CHECK(error_of({{"zzz", std::int64_t{1}}}) == "unknown key agent.zzz");
  CHECK(error_of({{"batch_size", std::string("64")}}) == "agent.batch_size must be an integer, got a string \"64\"");
  CHECK(error_of({{"batch_size", 64.0}}) == "agent.batch_size must be an integer, got a number 64.0");
  CHECK(error_of({{"batch_size", std::int64_t{0}}}) == "agent.batch_size = 0 is out of range: must be >= 1");
  CHECK(error_of({{"gamma", 1.5}}) == "agent.gamma = 1.5 is out of range: must be in [0, 1]");
  CHECK(error_of({{"lr", 0.0}}) == "agent.lr = 0.0 is out of range: must be > 0");
  CHECK(error_of({{"lr", std::nan("")}}) == "agent.lr = nan is out of range: must be > 0");
  CHECK(error_of({{"loss", std::string("l1")}}) == "agent.loss = \"l1\" is out of range: must be one of mse, huber");
  CHECK(error_of({{"hidden_sizes", IntList{256, 0}}}) == "agent.hidden_sizes = [256, 0] is out of range: must be >= 1");
  CHECK(error_of({{"double_q", std::int64_t{1}}}) == "agent.double_q must be a boolean, got an integer 1");
}

TEST_CASE("ConfigError carries table.key") {
  try {
    ConfigView view("agent", keys(), {{"gamma", 2.0}});
    FAIL("expected a ConfigError");
  } catch (const ConfigError& e) {
    CHECK(e.key() == "agent.gamma");
  }
}

TEST_CASE("reading an undeclared key or the wrong type is a plugin bug, reported as such") {
  ConfigView view("agent", keys(), {});
  CHECK_THROWS_WITH_AS(view.get_int("missing"), "plugin bug: agent.missing was read but never declared", ConfigError);
  CHECK_THROWS_WITH_AS(view.get_int("gamma"), "plugin bug: agent.gamma is declared as a number", ConfigError);
}

TEST_CASE("to_toml writes values TOML can read back") {
  CHECK(to_toml(Value(1.0)) == "1.0");
  CHECK(to_toml(Value(6.3e-4)) == "0.00063");
  CHECK(to_toml(Value(1e-8)) == "1e-08");
  CHECK(to_toml(Value(std::int64_t{-3})) == "-3");
  CHECK(to_toml(Value(std::string("a\"b"))) == "\"a\\\"b\"");
  CHECK(to_toml(Value(IntList{})) == "[]");
  CHECK(to_toml(Value(false)) == "false");
}

TEST_CASE("did you mean picks the closest plausible name only") {
  CHECK(did_you_mean("mpl", {"mlp", "tqn"}) == " (did you mean 'mlp'?)");
  CHECK(did_you_mean("cartpol", {"acrobot", "cartpole"}) == " (did you mean 'cartpole'?)");
  CHECK(did_you_mean("xyzzy", {"mlp", "tqn"}).empty());
  CHECK(Key("x", 1.0, "").min(0).max(1).constraint() == "in [0, 1]");
  CHECK(Key("x", 1.0, "").greater_than(0).max(1).constraint() == "in (0, 1]");
}
