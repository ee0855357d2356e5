// LunarLander-v2 on Box2D 2.4.1 against Gymnasium on Box2D 2.3 (data/gymnasium). Exact
// equality is impossible across Box2D versions; the contract is: the same random draws, per-step
// |obs difference| <= 1e-2 and equal flags up to the first leg or body contact, and Gymnasium's
// heuristic controller scoring the same on average.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>

#include "../../plugins/env/lunar_lander/heuristic.hpp"
#include "../support/plugins.hpp"
#include "io/csv.hpp"

using Csv = rle::engine::CsvTable;
using rle::test::make_env;

namespace {

const std::string kReference = RLE_TEST_REFERENCE_DIR;
constexpr double kTolerance = 1e-2;
constexpr double H = 400.0 / 30;

// Replays one episode's actions and compares the rows before the reference's first contact;
// returns the largest |obs difference| there. Every action is replayed, also after the contact,
// because each step draws from the generator that the next reset() continues.
double compare_until_contact(const Csv& csv, std::size_t first, std::size_t end, rle::Environment& env,
                             std::span<const float> reset_obs) {
  double worst = 0;
  auto compare = [&](std::size_t row, std::span<const float> obs) {
    for (int i = 0; i < 8; ++i) worst = std::max(worst, std::abs(obs[i] - csv.number(row, "obs_" + std::to_string(i))));
  };
  auto contact = [&](std::size_t row) {
    return csv.number(row, "obs_6") == 1 || csv.number(row, "obs_7") == 1 ||
           (csv.has("game_over") && csv.integer(row, "game_over") == 1);
  };
  bool touched = contact(first);
  if (!touched) compare(first, reset_obs);
  for (std::size_t row = first + 1; row < end; ++row) {
    CAPTURE(row);
    const auto s = env.step(csv.integer(row, "action"));
    touched = touched || contact(row);
    if (touched) continue;
    compare(row, s.observation);
    CHECK(s.terminated == (csv.integer(row, "terminated") == 1));
  }
  return worst;
}

template <class Policy>
double mean_return(std::uint64_t episodes, Policy policy) {
  auto env = make_env("lunar_lander");
  double total = 0;
  for (std::uint64_t seed = 0; seed < episodes; ++seed) {
    auto obs = env->reset(seed);
    std::vector<float> current(obs.begin(), obs.end());
    for (int t = 1; t <= 1000; ++t) {  // Gymnasium's default TimeLimit
      const auto s = env->step(policy(current));
      total += s.reward;
      current.assign(s.observation.begin(), s.observation.end());
      if (s.terminated) break;
    }
  }
  return total / static_cast<double>(episodes);
}

}  // namespace

TEST_CASE("LunarLander: reset(seed) draws Gymnasium's terrain, force and dispersion exactly") {
  const Csv cases(kReference + "/lunarlander_cases.csv");
  const Csv steps(kReference + "/lunarlander_trajectories.csv");
  REQUIRE(cases.size() >= 2);
  for (std::size_t c = 0; c < cases.size(); ++c) {
    const auto id = cases.at(c, "case_id");
    CAPTURE(id);
    rle::Generator rng(cases.unsigned_integer(c, "reset_seed"));
    for (int i = 0; i < 12; ++i) CHECK(rng.uniform(0, H / 2) == cases.number(c, "height_draw_" + std::to_string(i)));
    CHECK(rng.uniform(-1000, 1000) == cases.number(c, "force_draw_x"));
    CHECK(rng.uniform(-1000, 1000) == cases.number(c, "force_draw_y"));
    std::size_t rows = 0;
    for (std::size_t row = 0; row < steps.size(); ++row)
      if (steps.at(row, "case_id") == id) {
        CHECK(rng.uniform(-1, 1) == steps.number(row, "disp_draw_0"));
        CHECK(rng.uniform(-1, 1) == steps.number(row, "disp_draw_1"));
        ++rows;
      }
    CHECK(rows == cases.unsigned_integer(c, "n_steps") + 1);
  }
}

TEST_CASE("LunarLander: reference cases within 1e-2 up to the first contact") {
  const Csv cases(kReference + "/lunarlander_cases.csv");
  const Csv steps(kReference + "/lunarlander_trajectories.csv");
  for (std::size_t c = 0; c < cases.size(); ++c) {
    const auto id = cases.at(c, "case_id");
    CAPTURE(id);
    std::size_t first = 0;
    while (steps.at(first, "case_id") != id) ++first;
    std::size_t end = first;
    while (end < steps.size() && steps.at(end, "case_id") == id) ++end;
    auto env = make_env("lunar_lander");
    const double worst =
        compare_until_contact(steps, first, end, *env, env->reset(cases.unsigned_integer(c, "reset_seed")));
    MESSAGE(id << ": max |obs diff| before contact " << worst);
    CHECK(worst <= kTolerance);
  }
}

TEST_CASE("LunarLander: seeded episodes within 1e-2 up to the first contact") {
  const Csv steps(kReference + "/lunarlander_seeded.csv");
  std::unique_ptr<rle::Environment> env;
  std::string current_seed;
  double worst = 0;
  int episodes = 0;
  for (std::size_t first = 0; first < steps.size();) {
    std::size_t end = first + 1;
    while (end < steps.size() && steps.integer(end, "t") != 0) ++end;
    const auto seed = steps.at(first, "seed");
    CAPTURE(seed);
    if (seed != current_seed) {
      env = make_env("lunar_lander");
      current_seed = seed;
    }
    auto obs = steps.integer(first, "episode") == 0 ? env->reset(std::stoull(seed)) : env->reset(std::nullopt);
    worst = std::max(worst, compare_until_contact(steps, first, end, *env, obs));
    ++episodes;
    first = end;
  }
  MESSAGE(episodes << " seeded episodes: max |obs diff| before contact " << worst);
  CHECK(episodes >= 2);
  CHECK(worst <= kTolerance);
}

TEST_CASE("LunarLander: Gymnasium's heuristic controller averages within 10 of 237 over 1,000 episodes") {
  const double heuristic_mean = mean_return(1000, rle::lunar_lander::heuristic);
  rle::Generator rng(0);
  const double random_mean = mean_return(1000, [&](std::span<const float>) { return std::int64_t(rng.below(4)); });
  // Box2D 2.3's for the same seeds and actions: docs/reproduction.md (tools/lunar_physics).
  MESSAGE("heuristic mean return " << heuristic_mean << " (Box2D 2.3: 243.18; another 2.4.1 port: 237.5)");
  MESSAGE("uniform random mean return " << random_mean << " (Box2D 2.3: -181.59; another 2.4.1 port: about -201)");
  CHECK(std::abs(heuristic_mean - 237) <= 10);
  CHECK(std::abs(random_mean - -201) <= 25);
}

TEST_CASE("LunarLander: deterministic for a seed; v3 rebuilds the world, a fresh v2 and v3 agree") {
  // Two episodes (seeds 5 and 6) of a fixed action cycle, one trace per episode.
  auto run = [](const std::map<std::string, rle::Value>& config) {
    auto env = make_env("lunar_lander", config);
    std::vector<std::vector<float>> traces;
    for (std::uint64_t seed : {5ull, 6ull}) {
      auto& trace = traces.emplace_back();
      auto obs = env->reset(seed);
      trace.assign(obs.begin(), obs.end());
      for (int t = 0; t < 300; ++t) {
        const auto s = env->step(t % 4);
        trace.insert(trace.end(), s.observation.begin(), s.observation.end());
        trace.push_back(static_cast<float>(s.reward));
        if (s.terminated) break;
      }
    }
    return traces;
  };
  const auto v2 = run({}), v3 = run({{"version", std::int64_t{3}}});
  CHECK(v2 == run({}));
  CHECK(v3 == run({{"version", std::int64_t{3}}}));
  CHECK(v2[0] == v3[0]);  // both start from a fresh world

  auto env = make_env("lunar_lander");
  CHECK(env->spec().id == "LunarLander-v2");
  CHECK(env->spec().max_episode_steps == 1000);
  CHECK(env->spec().reward_threshold == 200.0);
  CHECK_THROWS_WITH(env->step(0), "LunarLander-v2: step() before reset()");
  env->reset(0);
  CHECK_THROWS_WITH(env->step(4), "LunarLander-v2: action 4 is not in Discrete(4)");
}
