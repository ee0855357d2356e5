// libFuzzer target: bytes as a checkpoint.rle, read by read_checkpoint into a training state as
// `engine run --resume` reads it (a DQN with a small MLP on CartPole; uniform or prioritized
// replay). The harness appends the bytes' SHA-256, so the digest holds and the fuzzer reaches the
// parser: the magic, the identity, LibTorch's archives, the PCG64 states, the replay plugin's
// state and the counters.
//
// Input layout:
//   byte 0 bit 0   the replay plugin: 0 uniform, 1 prioritized
//          bit 1   0: the rest is the checkpoint's body verbatim;
//                  1: the rest edits the body of a real checkpoint of this state, written at
//                     start-up: bytes 1-4 an offset (little-endian, modulo the body's size), bytes
//                     5-8 the length it is cut to (modulo its size + 1; 0: not cut), and
//                     the bytes after are XORed into it from the offset on
//
// Edits inside the four LibTorch archives (the networks, the optimizer, LibTorch's generator) are
// left out: a checkpoint is trusted as far as LibTorch's reader goes (README.md, "Findings").
//
// Read or refused as bad input (an rle::Error: exit 2, one line) is the only way an input may end;
// any other exception (std::bad_alloc: an allocation of what a length field claims, a LibTorch
// error that escaped) is a finding, as is a crash or a sanitizer report.
#include <torch/torch.h>

#include <cstdint>
#include <cstring>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "contracts/components.hpp"
#include "fuzz_support.hpp"
#include "io/files.hpp"
#include "io/sha256.hpp"
#include "rle/network.hpp"
#include "rle/random.hpp"
#include "rle/replay.hpp"
#include "train/adam.hpp"
#include "train/checkpoint.hpp"
#include "train/counters.hpp"

namespace fs = std::filesystem;
using namespace rle;
using namespace rle::engine;

namespace {

constexpr const char* kTarget = "fuzz_checkpoint";
constexpr std::int64_t kSteps = 200;  // the steps of the real checkpoint

// A run's state, as the trainer holds it, and the body of a real checkpoint of it.
struct Run {
  Plan plan;
  std::shared_ptr<QNetwork> online, target;
  std::unique_ptr<Adam> optimizer;
  Generator explore{SeedSequence(1, {1})}, replay_stream{SeedSequence(1, {2})};
  std::unique_ptr<ReplayBuffer> replay;
  Counters counters;
  std::string identity, body;
  fs::path file;

  explicit Run(const std::string& replay_plugin)
      : plan(fuzz::plan_of(replay_plugin, "extends = \"" RLE_FUZZ_CONFIG_DIR "/dqn_cartpole.toml\"\n"
                                          "[network]\nhidden_sizes = [8]\n"
                                          "[replay]\nplugin = \"" +
                                              replay_plugin + "\"\nbuffer_size = 64\n")) {
    auto env = make_environment(plan);
    const EnvSpec spec = env->spec();
    online = make_network(plan, spec);
    target = make_network(plan, spec);
    optimizer = std::make_unique<Adam>(online->parameters(), 1e-3, 1e-8);
    replay = make_replay(plan, ReplayContext{spec.observation.size(), 0.99, 1000});
    identity = checkpoint_identity(plan, plan.time_limit(spec));
    file = fuzz::workdir(kTarget) / (replay_plugin + ".rle");
    play(*env);
    write_checkpoint(file, identity, state());
    const std::string bytes = read_file(file);
    body = bytes.substr(0, bytes.size() - 64);
    archives = zip_archives(body);
    if (archives.size() < 4) fuzz::finding(kTarget, "the real checkpoint holds fewer than 4 LibTorch archives");
  }

  // The [begin, end) byte ranges of the LibTorch archives (zip files, each after its u64 length).
  static std::vector<std::pair<std::size_t, std::size_t>> zip_archives(const std::string& bytes) {
    std::vector<std::pair<std::size_t, std::size_t>> found;
    for (std::size_t at = bytes.find("PK\x03\x04", 8); at != std::string::npos; at = bytes.find("PK\x03\x04", at + 1)) {
      std::uint64_t length = 0;
      std::memcpy(&length, bytes.data() + at - 8, 8);
      if (length < 22 || length > bytes.size() - at) continue;  // a zip file's own local header
      found.emplace_back(at, at + length);
      at += length - 1;
    }
    return found;
  }
  bool edits_an_archive(std::size_t begin, std::size_t end) const {
    for (const auto& [first, last] : archives)
      if (begin < last && first < end) return true;
    return false;
  }
  std::vector<std::pair<std::size_t, std::size_t>> archives;

  TrainingState state() { return {plan, *online, *target, *optimizer, explore, replay_stream, *replay, counters}; }

  // kSteps of random play into the buffer, and one Adam step, so that every part has content.
  void play(Environment& env) {
    auto obs = env.reset(1);
    std::vector<float> current(obs.begin(), obs.end());
    for (std::int64_t t = 0; t < kSteps; ++t) {
      const auto action = static_cast<std::int64_t>(explore.below(2));
      const Step s = env.step(action);
      const bool truncated = ++counters.episode_length >= 100;
      replay->add({current, action, s.reward, s.observation, s.terminated, truncated});
      counters.actions.push_back(static_cast<std::int32_t>(action));
      current.assign(s.observation.begin(), s.observation.end());
      if (s.terminated || truncated) {
        const auto first = env.reset(std::nullopt);
        current.assign(first.begin(), first.end());
        counters.episode_length = 0;
        ++counters.episode;
      }
    }
    counters.t = kSteps;
    counters.obs = current;
    optimizer->zero_grad();
    online->forward(torch::ones({4, 4})).sum().backward();
    optimizer->step();
  }
};

Run* runs[2] = {nullptr, nullptr};

std::uint32_t u32(const std::uint8_t* p) {
  std::uint32_t v = 0;
  std::memcpy(&v, p, 4);
  return v;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  torch::set_num_threads(1);
  runs[0] = new Run("uniform");
  runs[1] = new Run("prioritized");
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return -1;
  Run& run = *runs[data[0] & 1];
  std::string body;
  if (data[0] & 2) {
    if (size < 9) return -1;
    body = run.body;
    const std::size_t offset = u32(data + 1) % body.size();
    // LibTorch's archive reader (TorchScript's importer) is not made for crafted input: it crashes
    // on some (README.md, "Findings"). An edit inside an archive is left out; its length may change.
    if (size > 9 && run.edits_an_archive(offset, offset + (size - 9))) return -1;
    for (std::size_t i = 9; i < size && offset + i - 9 < body.size(); ++i) body[offset + i - 9] ^= data[i];
    if (const std::uint32_t cut = u32(data + 5); cut != 0) body.resize(cut % (body.size() + 1));
  } else {
    body.assign(reinterpret_cast<const char*>(data + 1), size - 1);
  }
  fuzz::write_file(run.file, body + sha256_hex(body));
  fuzz::expect_read_or_refused(kTarget, [&] { read_checkpoint(run.file, run.identity, run.state()); });
  return 0;
}
