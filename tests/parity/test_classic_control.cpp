// Classic control against trajectories recorded from Gymnasium 0.29.1 itself: CartPole-v1 and
// Acrobot-v1 from data/gymnasium, MountainCar-v0, MountainCarContinuous-v0 and Pendulum-v1
// from tests/parity/reference (record.py there). Every observation bit, reward, flag and float64
// state; the discretized environments with the float32 action each bin maps to.
#include <doctest/doctest.h>

#include <bit>
#include <cmath>
#include <cstdio>
#include <set>

#include "../support/plugins.hpp"
#include "io/csv.hpp"

using Csv = rle::engine::CsvTable;
using rle::test::make_env;

namespace {

const std::string kShared = RLE_TEST_REFERENCE_DIR;
const std::string kOwn = RLE_TEST_OWN_REFERENCE_DIR;

// Distance in float32 units in the last place.
std::int64_t ulps(float a, float b) {
  auto key = [](float x) {
    const auto i = std::bit_cast<std::int32_t>(x);
    return i < 0 ? std::int64_t{std::numeric_limits<std::int32_t>::min()} - i : std::int64_t{i};
  };
  return std::abs(key(a) - key(b));
}

void check_obs(const Csv& csv, std::size_t row, std::span<const float> obs, std::int64_t tolerance_ulps = 0) {
  for (std::size_t i = 0; i < obs.size(); ++i) {
    const float expected = static_cast<float>(csv.number(row, "obs_" + std::to_string(i)));
    INFO("obs_" << i << " expected " << expected << " got " << obs[i]);
    CHECK(ulps(obs[i], expected) <= tolerance_ulps);
  }
  CHECK(!csv.has("obs_" + std::to_string(obs.size())));
}

// The discretized environments' files name each row's action_bins and bin_mode.
std::map<std::string, rle::Value> config_of(const Csv& csv, std::size_t row) {
  if (!csv.has("action_bins")) return {};
  return {{"action_bins", std::int64_t{csv.integer(row, "action_bins")}}, {"bin_mode", csv.at(row, "bin_mode")}};
}

std::string config_key(const Csv& csv, std::size_t row) {
  return csv.has("action_bins") ? csv.at(row, "action_bins") + "," + csv.at(row, "bin_mode") : "";
}

std::vector<double> columns(const Csv& csv, std::size_t row, const std::string& prefix) {
  std::vector<double> values;
  for (int i = 0; csv.has(prefix + std::to_string(i)); ++i)
    values.push_back(csv.number(row, prefix + std::to_string(i)));
  return values;
}

// The explicit-initial-state cases: reset(seed=0), set the state, replay the actions.
void replay_cases(const std::string& env_name, const std::string& dir, const std::string& prefix) {
  const Csv cases(dir + "/" + prefix + "_cases.csv");
  const Csv steps(dir + "/" + prefix + "_trajectories.csv");
  REQUIRE(cases.size() > 0);
  std::size_t row = 0, replayed = 0;
  for (std::size_t c = 0; c < cases.size(); ++c) {
    const std::string id = cases.at(c, "case_id");
    CAPTURE(id);
    auto env = make_env(env_name, config_of(cases, c));
    const auto limit = env->spec().max_episode_steps;
    env->reset(0);
    while (row < steps.size() && steps.at(row, "case_id") != id) ++row;
    REQUIRE(row < steps.size());
    REQUIRE(steps.integer(row, "t") == 0);
    check_obs(steps, row, env->set_state(columns(cases, c, "init_state_")));
    double episode_return = 0;
    std::int64_t t = 0;
    for (++row; row < steps.size() && steps.at(row, "case_id") == id; ++row) {
      t = steps.integer(row, "t");
      CAPTURE(t);
      const auto s = env->step(steps.integer(row, "action"));
      episode_return += s.reward;
      check_obs(steps, row, s.observation);
      CHECK(s.reward == steps.number(row, "reward"));
      CHECK(s.terminated == (steps.integer(row, "terminated") == 1));
      CHECK((t >= limit) == (steps.integer(row, "truncated") == 1));
      CHECK(env->state() == columns(steps, row, "state_"));
    }
    CHECK(t == cases.integer(c, "n_steps"));
    CHECK(episode_return == cases.number(c, "episode_return"));
    ++replayed;
  }
  CHECK(replayed == cases.size());
}

// Seeded episodes: episode 0 is reset(seed=seed), episode 1 reset() continuing the stream.
void replay_seeded(const std::string& env_name, const std::string& dir, const std::string& prefix,
                   std::int64_t reset_obs_ulps) {
  const Csv steps(dir + "/" + prefix + "_seeded.csv");
  REQUIRE(steps.size() > 0);
  std::unique_ptr<rle::Environment> env;
  std::string current;
  std::size_t episodes = 0;
  for (std::size_t row = 0; row < steps.size(); ++row) {
    const auto seed = steps.at(row, "seed");
    const auto episode = steps.integer(row, "episode");
    const auto t = steps.integer(row, "t");
    CAPTURE(seed);
    CAPTURE(episode);
    CAPTURE(t);
    if (t == 0) {
      if (seed + config_key(steps, row) != current) {
        env = make_env(env_name, config_of(steps, row));
        current = seed + config_key(steps, row);
      }
      auto obs = episode == 0 ? env->reset(std::stoull(seed)) : env->reset(std::nullopt);
      check_obs(steps, row, obs, reset_obs_ulps);
      ++episodes;
      continue;
    }
    const auto s = env->step(steps.integer(row, "action"));
    check_obs(steps, row, s.observation);
    CHECK(s.reward == steps.number(row, "reward"));
    CHECK(s.terminated == (steps.integer(row, "terminated") == 1));
    CHECK((t >= env->spec().max_episode_steps) == (steps.integer(row, "truncated") == 1));
  }
  CHECK(episodes >= 2);
}

// reset(seed=seed) for many seeds: the observation and the float64 state.
void replay_resets(const std::string& env_name, const std::string& prefix) {
  const Csv resets(kOwn + "/" + prefix + "_resets.csv");
  REQUIRE(resets.size() >= 100);
  auto env = make_env(env_name);
  for (std::size_t row = 0; row < resets.size(); ++row) {
    CAPTURE(resets.at(row, "seed"));
    check_obs(resets, row, env->reset(resets.unsigned_integer(row, "seed")));
    CHECK(env->state() == columns(resets, row, "state_"));
  }
}

// The action generators of the reference README (lcg, pump, const:k).
class Policy {
 public:
  Policy(std::string name, std::uint64_t lcg_seed) : name_(std::move(name)), x_(lcg_seed) {}

  std::int64_t operator()(std::span<const float> obs, std::int64_t n) {
    if (name_ == "lcg") {
      x_ = 6364136223846793005ull * x_ + 1442695040888963407ull;
      return static_cast<std::int64_t>((x_ >> 33) % static_cast<std::uint64_t>(n));
    }
    if (name_ == "pump") return obs.back() >= 0 ? n - 1 : 0;  // push along the velocity
    REQUIRE(name_.starts_with("const:"));
    return std::stoll(name_.substr(6));
  }

 private:
  std::string name_;
  std::uint64_t x_;
};

// FNV-1a 64 over the bytes of every observation (float32), reward (float64) and flag (one byte).
class Digest {
 public:
  void add(const void* data, std::size_t size) {
    for (std::size_t i = 0; i < size; ++i) h_ = (h_ ^ static_cast<const unsigned char*>(data)[i]) * 0x100000001b3ull;
  }
  void add(std::span<const float> obs) { add(obs.data(), obs.size_bytes()); }
  void add(const rle::Step& s, bool truncated) {
    add(s.observation);
    add(&s.reward, sizeof s.reward);
    const unsigned char flags[2] = {s.terminated, truncated};
    add(flags, sizeof flags);
  }
  std::string hex() const {
    char text[17];
    std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(h_));
    return text;
  }

 private:
  std::uint64_t h_ = 0xcbf29ce484222325ull;
};

// Whole episodes, to termination or the time limit, each compared through its digest; returns the
// number of steps compared.
std::int64_t replay_digests(const std::string& env_name, const std::string& prefix) {
  static_assert(std::endian::native == std::endian::little, "the digests hash little-endian bytes");
  const Csv episodes(kOwn + "/" + prefix + "_digests.csv");
  REQUIRE(episodes.size() > 0);
  std::unique_ptr<rle::Environment> env;
  std::optional<Policy> policy;
  std::int64_t steps = 0;
  for (std::size_t row = 0; row < episodes.size(); ++row) {
    CAPTURE(episodes.at(row, "seed"));
    CAPTURE(config_key(episodes, row));
    CAPTURE(episodes.at(row, "policy"));
    CAPTURE(episodes.at(row, "episode"));
    const bool first = episodes.integer(row, "episode") == 0;
    if (first) {  // one generator and one policy across the seed's two episodes
      env = make_env(env_name, config_of(episodes, row));
      policy.emplace(episodes.at(row, "policy"), episodes.unsigned_integer(row, "lcg_seed"));
    }
    const auto n = env->spec().action.n, limit = env->spec().max_episode_steps;
    auto obs = env->reset(first ? std::optional<std::uint64_t>(episodes.unsigned_integer(row, "seed")) : std::nullopt);
    Digest digest;
    digest.add(obs);
    std::vector<float> last(obs.begin(), obs.end());
    double episode_return = 0;
    std::int64_t t = 0;
    bool terminated = false;
    while (!terminated && t < limit) {
      const auto s = env->step((*policy)(last, n));
      ++t;
      terminated = s.terminated;
      episode_return += s.reward;
      digest.add(s, t >= limit);
      last.assign(s.observation.begin(), s.observation.end());
    }
    steps += t;
    CHECK(t == episodes.integer(row, "n_steps"));
    CHECK(terminated == (episodes.integer(row, "terminated") == 1));
    CHECK((t >= limit) == (episodes.integer(row, "truncated") == 1));
    CHECK(episode_return == episodes.number(row, "episode_return"));
    check_obs(episodes, row, last);
    CHECK(digest.hex() == episodes.at(row, "fnv1a"));
  }
  return steps;
}

// Every bin of several counts in both modes: reset(seed=0), one step with it.
void replay_bins(const std::string& env_name, const std::string& prefix) {
  const Csv bins(kOwn + "/" + prefix + "_bins.csv");
  REQUIRE(bins.size() > 0);
  std::set<std::string> modes;
  for (std::size_t row = 0; row < bins.size(); ++row) {
    CAPTURE(config_key(bins, row));
    CAPTURE(bins.at(row, "action"));
    auto env = make_env(env_name, config_of(bins, row));
    CHECK(env->spec().action.n == bins.integer(row, "action_bins"));
    env->reset(0);
    const auto s = env->step(bins.integer(row, "action"));
    CHECK(s.reward == bins.number(row, "reward"));
    check_obs(bins, row, s.observation);
    modes.insert(bins.at(row, "bin_mode"));
  }
  CHECK(modes == std::set<std::string>{"centers", "endpoints"});
}

}  // namespace

TEST_CASE("CartPole-v1: explicit initial states replay bit-exactly") { replay_cases("cartpole", kShared, "cartpole"); }
TEST_CASE("CartPole-v1: seeded episodes replay bit-exactly") { replay_seeded("cartpole", kShared, "cartpole", 0); }
TEST_CASE("Acrobot-v1: explicit initial states replay bit-exactly") { replay_cases("acrobot", kShared, "acrobot"); }
// Gymnasium computes Acrobot's reset observation with numpy's float32 trigonometry; one ULP there.
TEST_CASE("Acrobot-v1: seeded episodes replay bit-exactly") { replay_seeded("acrobot", kShared, "acrobot", 1); }

// The plugin and the reference files' prefix of each environment recorded by tests/parity/reference/record.py.
constexpr std::pair<const char*, const char*> kRecorded[] = {
    {"mountain_car", "mountaincar"}, {"mountain_car_continuous", "mountaincar_continuous"}, {"pendulum", "pendulum"}};

TEST_CASE("MountainCar-v0, MountainCarContinuous-v0, Pendulum-v1: reset observations for many seeds") {
  for (const auto& [name, prefix] : kRecorded) {
    CAPTURE(std::string(name));
    replay_resets(name, prefix);
  }
}
TEST_CASE("MountainCar-v0, MountainCarContinuous-v0, Pendulum-v1: explicit initial states replay bit-exactly") {
  for (const auto& [name, prefix] : kRecorded) {
    CAPTURE(std::string(name));
    replay_cases(name, kOwn, prefix);
  }
}
TEST_CASE("MountainCar-v0, MountainCarContinuous-v0, Pendulum-v1: seeded episodes replay bit-exactly") {
  for (const auto& [name, prefix] : kRecorded) {
    CAPTURE(std::string(name));
    replay_seeded(name, kOwn, prefix, 0);
  }
}
TEST_CASE("MountainCar-v0, MountainCarContinuous-v0, Pendulum-v1: whole episodes replay bit-exactly (digests)") {
  for (const auto& [name, prefix] : kRecorded) {
    CAPTURE(std::string(name));
    MESSAGE(std::string(name) << ": " << replay_digests(name, prefix) << " steps compared");
  }
}
TEST_CASE("MountainCarContinuous-v0, Pendulum-v1: every bin of both bin modes") {
  replay_bins("mountain_car_continuous", "mountaincar_continuous");
  replay_bins("pendulum", "pendulum");
}

TEST_CASE("environments are deterministic given the reset seed and the actions") {
  for (const char* name : {"cartpole", "acrobot", "mountain_car", "mountain_car_continuous", "pendulum"}) {
    CAPTURE(name);
    auto a = make_env(name), b = make_env(name);
    const auto n = a->spec().action.n;
    for (std::uint64_t seed : {0ull, 7ull, 1693526400ull}) {
      auto oa = a->reset(seed);
      std::vector<float> first(oa.begin(), oa.end());
      auto ob = b->reset(seed);
      CHECK(std::equal(first.begin(), first.end(), ob.begin()));
      for (int t = 0; t < 300; ++t) {
        const auto sa = a->step(t % n), sb = b->step(t % n);
        CHECK(std::equal(sa.observation.begin(), sa.observation.end(), sb.observation.begin()));
        CHECK(sa.reward == sb.reward);
        CHECK(sa.terminated == sb.terminated);
        if (sa.terminated) break;
      }
    }
  }
}

TEST_CASE("specs and invalid actions") {
  auto cartpole = make_env("cartpole");
  CHECK(cartpole->spec().id == "CartPole-v1");
  CHECK(cartpole->spec().observation.size() == 4);
  CHECK(cartpole->spec().action.n == 2);
  CHECK(cartpole->spec().max_episode_steps == 500);
  CHECK(cartpole->spec().reward_threshold == 475.0);
  cartpole->reset(1);
  CHECK_THROWS_WITH(cartpole->step(2), "CartPole-v1: action 2 is not in Discrete(2)");

  auto acrobot = make_env("acrobot");
  CHECK(acrobot->spec().id == "Acrobot-v1");
  CHECK(acrobot->spec().observation.size() == 6);
  CHECK(acrobot->spec().action.n == 3);
  CHECK(acrobot->spec().reward_threshold == -100.0);
  acrobot->reset(1);
  CHECK_THROWS_WITH(acrobot->step(-1), "Acrobot-v1: action -1 is not in Discrete(3)");
  CHECK_THROWS(acrobot->set_state(std::vector<double>{1.0}));

  auto car = make_env("mountain_car");
  CHECK(car->spec().id == "MountainCar-v0");
  CHECK(car->spec().observation.low == std::vector<float>{-1.2f, -0.07f});
  CHECK(car->spec().observation.high == std::vector<float>{0.6f, 0.07f});
  CHECK(car->spec().action.n == 3);
  CHECK(car->spec().max_episode_steps == 200);
  CHECK(car->spec().reward_threshold == -110.0);
  car->reset(1);
  CHECK_THROWS_WITH(car->step(3), "MountainCar-v0: action 3 is not in Discrete(3)");
  CHECK_THROWS_WITH(car->set_state(std::vector<double>{1.0}), "MountainCar-v0: set_state() takes 2 values");

  auto continuous = make_env("mountain_car_continuous", {{"action_bins", std::int64_t{7}}});
  CHECK(continuous->spec().id == "MountainCarContinuous-v0");
  CHECK(continuous->spec().observation.size() == 2);
  CHECK(continuous->spec().action.n == 7);
  CHECK(continuous->spec().max_episode_steps == 999);
  CHECK(continuous->spec().reward_threshold == 90.0);
  continuous->reset(1);
  CHECK_THROWS_WITH(continuous->step(7), "MountainCarContinuous-v0: action 7 is not in Discrete(7)");
  CHECK_THROWS_WITH(continuous->set_state(std::vector<double>{}),
                    "MountainCarContinuous-v0: set_state() takes 2 values");

  auto pendulum = make_env("pendulum");
  CHECK(pendulum->spec().id == "Pendulum-v1");
  CHECK(pendulum->spec().observation.low == std::vector<float>{-1, -1, -8});
  CHECK(pendulum->spec().observation.high == std::vector<float>{1, 1, 8});
  CHECK(pendulum->spec().action.n == 5);
  CHECK(pendulum->spec().max_episode_steps == 200);
  CHECK(!pendulum->spec().reward_threshold);
  pendulum->reset(1);
  CHECK_THROWS_WITH(pendulum->step(-1), "Pendulum-v1: action -1 is not in Discrete(5)");
  CHECK_THROWS_WITH(pendulum->set_state(std::vector<double>{1, 2, 3}), "Pendulum-v1: set_state() takes 2 values");
}

TEST_CASE("action_bins and bin_mode are validated") {
  for (const char* name : {"mountain_car_continuous", "pendulum"}) {
    CAPTURE(name);
    CHECK_THROWS_AS(make_env(name, {{"action_bins", std::int64_t{1}}}), rle::ConfigError);
    CHECK_THROWS_AS(make_env(name, {{"bin_mode", std::string("edges")}}), rle::ConfigError);
  }
}
