// Environments whose keys() throws: a std::exception and a value of another type. keys() is static
// and runs wherever the engine binds a config, so these have a plugin file of their own.
#include <stdexcept>

#include "rle/environment.hpp"

namespace {

template <bool kStdException>
class KeysThrow final : public rle::Environment {
 public:
  static rle::Keys keys() {
    if constexpr (kStdException) throw std::runtime_error("keys are not for today");
    else throw 42;
  }
  explicit KeysThrow(const rle::ConfigView&) {}
  const rle::EnvSpec& spec() const override { return spec_; }
  std::span<const float> reset(std::optional<std::uint64_t>) override { return obs_; }
  rle::Step step(std::int64_t) override { return {obs_, 0.0, true}; }

 private:
  rle::EnvSpec spec_{"KeysThrow-v0", {{1}, {-1}, {1}}, {2}, std::nullopt, 10};
  float obs_[1] = {0};
};

}  // namespace

RLE_PLUGIN("keys_throw", "1.0.0",
           rle::environment<KeysThrow<true>>("keys_throw_error", "1.0.0", "keys() throws a std::runtime_error"),
           rle::environment<KeysThrow<false>>("keys_throw_int", "1.0.0", "keys() throws an int"))
