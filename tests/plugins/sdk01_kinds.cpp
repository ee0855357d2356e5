// A plugin written against SDK 0.1: its components named by the C kinds (RLE_KIND_*), through
// rle::component and in a manifest entry of its own. It must still build and load as what it says.
#include "rle/environment.hpp"
#include "rle/explorer.hpp"

namespace {

class Still final : public rle::Environment {
 public:
  static rle::Keys keys() { return {}; }
  explicit Still(const rle::ConfigView&) {}
  const rle::EnvSpec& spec() const override { return spec_; }
  std::span<const float> reset(std::optional<std::uint64_t>) override { return obs_; }
  rle::Step step(std::int64_t) override { return {obs_, 0.0, true}; }

 private:
  rle::EnvSpec spec_{.id = "Still-v0",
                     .observation = {.shape = {1}, .low = {-1}, .high = {1}},
                     .action = {.n = 2},
                     .max_episode_steps = 10};
  float obs_[1] = {0};
};

class First final : public rle::Explorer {
 public:
  static rle::Keys keys() { return {}; }
  First(const rle::ConfigView&, const rle::ExplorerContext&) {}
  std::int64_t act(const rle::QValues&, std::int64_t, rle::Generator&) override { return 0; }
  double value(std::int64_t) const override { return 0; }
  std::string_view value_name() const override { return "none"; }
};

}  // namespace

RLE_PLUGIN("sdk01_kinds", "1.0.0",
           rle::component<std::unique_ptr<rle::Environment>, Still>(RLE_KIND_ENVIRONMENT, "sdk01_still", "1.0.0",
                                                                    "named by RLE_KIND_ENVIRONMENT"),
           rle_component{RLE_KIND_EXPLORER, "sdk01_first", "1.0.0", "named by RLE_KIND_EXPLORER",
                         &rle::factory_of<std::unique_ptr<rle::Explorer>, First, rle::ExplorerContext>})
