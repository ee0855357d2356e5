// The SDK's generator against numpy 1.24's own outputs.
#include <doctest/doctest.h>

#include <cmath>
#include <set>

#include "rle/random.hpp"

using rle::Generator;
using rle::SeedSequence;

TEST_CASE("SeedSequence.generate_state matches numpy") {
  CHECK(SeedSequence(1693526400).generate_state32(4) ==
        std::vector<std::uint32_t>{3561597847u, 2706099455u, 861017666u, 43270563u});
  CHECK(SeedSequence(0).generate_state64(4) ==
        std::vector<std::uint64_t>{15793235383387715774ull, 12390638538380655177ull, 2361836109651742017ull,
                                   3188717715514472916ull});
  // Entropy wider than 32 bits, and spawn keys (the engine's per-role streams).
  CHECK(SeedSequence((1ull << 40) + 5).generate_state32(3) ==
        std::vector<std::uint32_t>{3767146251u, 3672381269u, 2127416108u});
  CHECK(SeedSequence(1693526400, {3}).generate_state32(4) ==
        std::vector<std::uint32_t>{3200304250u, 1055047535u, 637358703u, 786626735u});
  CHECK(SeedSequence(7, {1, 2}).generate_state32(2) == std::vector<std::uint32_t>{2032283795u, 2456193708u});
}

TEST_CASE("PCG64 raw outputs match numpy's random_raw") {
  struct Case {
    std::uint64_t seed;
    std::uint64_t raw[3];
  };
  const Case cases[] = {
      {0, {11749869230777074271ull, 4976686463289251617ull, 755828109848996024ull}},
      {42, {14276969152011380360ull, 8095878257575067585ull, 15838336090824644132ull}},
      {1693526400, {17155843504431838809ull, 10839001344770561943ull, 17171183124446264748ull}},
      {18446744073709551615ull, {12544278110101001871ull, 15593249672699323225ull, 136562751618339402ull}},
  };
  for (const auto& c : cases) {
    Generator g(c.seed);
    for (auto expected : c.raw) CHECK(g.next_u64() == expected);
  }
}

TEST_CASE("random() and uniform() match numpy bit for bit") {
  Generator g(1693526400);
  CHECK(g.random() == 0x1.dc2b998b1fb46p-1);
  CHECK(g.random() == 0x1.2cd7bc97560fap-1);
  CHECK(g.random() == 0x1.dc989826539a7p-1);

  // CartPole's reset: uniform(-0.05, 0.05, size=4).
  Generator cartpole(0);
  const double expected[] = {0.013696168732145436, -0.02302132862361297, -0.045902647606380534, -0.04834723644714709};
  for (double e : expected) CHECK(cartpole.uniform(-0.05, 0.05) == e);

  Generator terrain(12345);  // LunarLander's terrain draws: uniform(0, H/2)
  const double h[] = {1.5155734831144645, 2.111722264731686, 5.315769715551561};
  for (double e : h) CHECK(terrain.uniform(0, 400.0 / 30 / 2) == e);
}

TEST_CASE("below(n) is in range, covers it, and is reproducible") {
  Generator a(5), b(5);
  std::set<std::uint64_t> seen;
  for (int i = 0; i < 2000; ++i) {
    const auto x = a.below(7);
    CHECK(x < 7);
    CHECK(x == b.below(7));
    seen.insert(x);
  }
  CHECK(seen.size() == 7);
  CHECK(a.below(1) == 0);
}

TEST_CASE("state() round-trips the stream") {
  Generator g(99);
  g.next_u64();
  const auto saved = g.state();
  const auto next = g.next_u64();
  g.next_u64();
  g.set_state(saved);
  CHECK(g.next_u64() == next);
}

TEST_CASE("reseed: a seed starts the stream again, no seed continues it, the first reset always has one") {
  std::optional<Generator> rng;
  const double first = reseed(rng, 7).random();
  REQUIRE(rng);
  const double second = reseed(rng, std::nullopt).random();  // continues
  Generator expected(7);
  CHECK(first == expected.random());
  CHECK(second == expected.random());
  CHECK(reseed(rng, 7).random() == Generator(7).random());
  std::optional<Generator> unseeded;
  reseed(unseeded, std::nullopt);  // from the OS
  CHECK(unseeded.has_value());
}
