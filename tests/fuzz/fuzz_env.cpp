// libFuzzer target: the input drives the environment plugins (cartpole, acrobot, lunar_lander,
// mountain_car, mountain_car_continuous, pendulum), built from their plugin files through the
// registry, as the engine builds them.
//
// Input layout:
//   byte 0      environment: bits 4-5 = 1, 2, 3 mountain_car, mountain_car_continuous, pendulum
//               (the continuous two with action_bins = 2 + bits 0-2); bits 4-5 = 0: bits 0-1
//               (mod 3) cartpole, acrobot, lunar_lander, for lunar_lander bit 2 picks version 3
//               (a new Box2D world per reset) and bit 3 a non-default gravity
//   byte 1      lunar_lander's gravity when bit 3 is set: -0.5 - 0.1 * (byte % 115), in (-12, 0)
//   bytes 2-9   the 64-bit seed of the first reset(seed), little-endian
//   then        one byte per action: below 0xE0, byte % n (a valid action); 0xE0-0xEF an action out
//               of range (which must throw rle::EnvironmentError, anything else is a finding);
//               0xF0-0xF7 reset() mid-episode; 0xF8-0xFF reset(seed') with seed' = the byte
//
// Invariants (a violation is reported with abort()): every observation has
// spec().observation.size() finite values, every reward is finite, a valid action never throws,
// an invalid one throws rle::EnvironmentError and nothing else, and a second instance fed the same
// seeds and actions returns bit-identical observations, rewards and terminations (the SDK's
// "deterministic given its reset seed and the actions played"). An episode ends (reset()) when
// terminated or after 500 steps, the cap the paper's configs use.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "fuzz_support.hpp"
#include "rle/environment.hpp"
#include "rle/error.hpp"
#include "setup/registry.hpp"

namespace fs = std::filesystem;
using namespace rle;
using namespace rle::engine;

namespace {

constexpr const char* kEnvs[] = {"cartpole", "acrobot", "lunar_lander", "mountain_car", "mountain_car_continuous",
                                 "pendulum"};
constexpr std::int64_t kEpisodeCap = 500;

const Registry* registry = nullptr;
std::string context;  // what the current input does, for a finding's message

[[noreturn]] void finding(const std::string& what) { fuzz::finding("fuzz_env", what + " (" + context + ")"); }

std::unique_ptr<Environment> make(const std::string& name, const std::map<std::string, Value>& given) {
  const Component& component = registry->find(Kind::environment, name);
  ConfigView view("env", component.factory->keys(), given);
  auto env = factory<EnvironmentFactory>(component).make(view);
  if (!env) finding("factory returned null");
  return env;
}

void check_observation(const Environment& env, std::span<const float> obs, const char* where) {
  const auto expected = static_cast<std::size_t>(env.spec().observation.size());
  if (obs.size() != expected)
    finding(std::string(where) + " returned " + std::to_string(obs.size()) + " observation values, the spec says " +
            std::to_string(expected));
  for (std::size_t i = 0; i < obs.size(); ++i)
    if (!std::isfinite(obs[i])) finding(std::string(where) + ": observation[" + std::to_string(i) + "] is not finite");
}

// Two instances, driven alike; everything they return must agree bit for bit.
struct Pair {
  std::unique_ptr<Environment> a, b;

  void compare(std::span<const float> x, std::span<const float> y, const char* where) const {
    check_observation(*a, x, where);
    if (x.size() != y.size() || std::memcmp(x.data(), y.data(), x.size() * sizeof(float)) != 0)
      finding(std::string(where) + ": two instances with the same seeds and actions differ");
  }
  void reset(std::optional<std::uint64_t> seed) {
    const auto x = a->reset(seed);
    const auto y = b->reset(seed);
    compare(x, y, "reset()");
  }
  // Returns whether the episode terminated.
  bool step(std::int64_t action) {
    const Step x = a->step(action);
    const Step y = b->step(action);
    compare(x.observation, y.observation, "step()");
    if (!std::isfinite(x.reward)) finding("step() returned a non-finite reward");
    if (std::memcmp(&x.reward, &y.reward, sizeof(double)) != 0 || x.terminated != y.terminated)
      finding("step(): two instances with the same seeds and actions differ");
    return x.terminated;
  }
};

// The out-of-range actions tried, chosen by the byte's low 4 bits.
std::int64_t invalid_action(std::uint8_t byte, std::int64_t n) {
  constexpr std::int64_t min = std::numeric_limits<std::int64_t>::min(), max = std::numeric_limits<std::int64_t>::max();
  const std::int64_t choices[16] = {-1, n,     n + 1, -2,   min,       max,          min + 1,   max - 1,
                                    -n, 2 * n, 255,   -255, 1LL << 32, -(1LL << 32), 1LL << 62, n + 1000};
  return choices[byte & 15];
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  // Only the environment plugins: the network plugins would bring LibTorch's start-up for nothing.
  const fs::path dir = RLE_FUZZ_PLUGIN_DIR;
  std::vector<fs::path> files;
  for (const char* name : kEnvs) files.push_back(dir / ("rle_" + std::string(name) + ".so"));
  auto* r = new Registry(files);
  r->require_no_rejected();
  for (const char* name : kEnvs) r->find(Kind::environment, name);  // throws if one is missing
  registry = r;
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 10) return -1;
  const int family = (data[0] >> 4) & 3;
  const std::string name = kEnvs[family ? 2 + family : (data[0] & 3) % 3];
  std::map<std::string, Value> given;
  if (name == "mountain_car_continuous" || name == "pendulum") given["action_bins"] = std::int64_t{2 + (data[0] & 7)};
  if (name == "lunar_lander") {
    if (data[0] & 4) given["version"] = std::int64_t{3};
    if (data[0] & 8) given["gravity"] = -0.5 - 0.1 * (data[1] % 115);
  }
  std::uint64_t seed = 0;
  for (int i = 0; i < 8; ++i) seed |= static_cast<std::uint64_t>(data[2 + i]) << (8 * i);
  context = name + (given.count("version") ? " v3" : "") +
            (given.count("gravity") ? " gravity " + std::to_string(std::get<double>(given["gravity"])) : "") +
            " seed " + std::to_string(seed);

  Pair env{make(name, given), make(name, given)};
  const std::int64_t n = env.a->spec().action.n;
  if (n <= 0) finding("spec().action.n = " + std::to_string(n));
  if (env.a->spec().observation.size() <= 0) finding("spec().observation.size() <= 0");

  env.reset(seed);
  std::int64_t t = 0;
  for (std::size_t i = 10; i < size; ++i) {
    const std::uint8_t byte = data[i];
    if (byte >= 0xF0) {
      env.reset(byte >= 0xF8 ? std::optional<std::uint64_t>(byte) : std::nullopt);
      t = 0;
      continue;
    }
    if (byte >= 0xE0) {
      const std::int64_t action = invalid_action(byte, n);
      for (Environment* e : {env.a.get(), env.b.get()}) {
        try {
          e->step(action);
        } catch (const EnvironmentError&) {
          continue;
        } catch (const std::exception& ex) {
          finding("step(" + std::to_string(action) +
                  ") threw another exception than rle::EnvironmentError: " + ex.what());
        }
        finding("step(" + std::to_string(action) + ") accepted an action out of Discrete(" + std::to_string(n) + ")");
      }
      continue;
    }
    const std::int64_t action = byte % n;
    bool terminated = false;
    try {
      terminated = env.step(action);
    } catch (const std::exception& ex) {
      finding("step(" + std::to_string(action) + ") threw: " + ex.what());
    }
    if (terminated || ++t >= kEpisodeCap) {
      env.reset(std::nullopt);
      t = 0;
    }
  }
  return 0;
}
