#include "train/checkpoint.hpp"

#include <torch/torch.h>

#include <functional>
#include <sstream>

#include "errors.hpp"
#include "io/files.hpp"
#include "io/sha256.hpp"
#include "rle/bytes.hpp"
#include "rle/network.hpp"
#include "rle/random.hpp"
#include "rle/replay.hpp"
#include "setup/boundary.hpp"
#include "setup/config.hpp"
#include "train/adam.hpp"
#include "train/counters.hpp"

namespace fs = std::filesystem;

namespace rle::engine {
namespace {

constexpr std::string_view kMagic = "rle checkpoint 5\n";
constexpr std::size_t kDigest = 64;  // hex digits of the SHA-256 at the end

using OutputArchive = torch::serialize::OutputArchive;
using InputArchive = torch::serialize::InputArchive;

std::string archive_bytes(const std::function<void(OutputArchive&)>& fill) {
  OutputArchive archive;
  fill(archive);
  std::ostringstream bytes;
  archive.save_to(bytes);
  return bytes.str();
}

void load_archive(const std::string& bytes, const std::function<void(InputArchive&)>& use) {
  std::istringstream in(bytes);
  InputArchive archive;
  archive.load_from(in);
  use(archive);
}

void read_networks(ByteReader& in, const TrainingState& state) {
  load_archive(in.get_string(), [&](auto& a) { state.online.load(a); });
  load_archive(in.get_string(), [&](auto& a) { state.target.load(a); });
  load_archive(in.get_string(), [&](auto& a) { state.optimizer.load(a); });
  load_archive(in.get_string(), [&](auto& a) {
    torch::Tensor rng;
    a.read("state", rng);
    at::Generator generator = at::detail::getDefaultCPUGenerator();  // a handle on the global one
    generator.set_state(rng);
  });
}

}  // namespace

std::string checkpoint_identity(const Plan& plan, std::int64_t max_episode_steps) {
  const std::string config = plan.to_toml(max_episode_steps);
  const std::string body = config.substr(config.find('\n') + 1);  // without the "resolved from FILE" line
  std::string id = "rle " RLE_SDK_VERSION "; " RLE_BUILD_FINGERPRINT "; config sha256 " + sha256_hex(body);
  for (const Role* role : {&plan.env, &plan.network, &plan.replay, &plan.explorer})
    id += "; " + role->component->name + " " + role->component->version + " (plugin " + role->component->plugin + " " +
          role->component->plugin_version + ")";
  return id;
}

void write_checkpoint(const fs::path& file, const std::string& identity, const TrainingState& state) {
  ByteWriter out;
  out.put_string(kMagic);
  out.put_string(identity);
  const std::int64_t step = state.counters.t;  // the checkpoint is written at the end of this step
  const PluginCall save_network{Kind::network, state.plan.network.component->name, "save()", Stage::run, step};
  plugin_call(save_network, [&] {
    out.put_string(archive_bytes([&](OutputArchive& a) { state.online.save(a); }));
    out.put_string(archive_bytes([&](OutputArchive& a) { state.target.save(a); }));
  });
  out.put_string(archive_bytes([&](OutputArchive& a) { state.optimizer.save(a); }));
  const auto torch_rng = at::detail::getDefaultCPUGenerator().get_state();
  out.put_string(archive_bytes([&](OutputArchive& a) { a.write("state", torch_rng); }));
  for (const Generator* g : {&state.explore_stream, &state.replay_stream}) out.put(g->state());
  ByteWriter replay;
  plugin_call({Kind::replay, state.plan.replay.component->name, "save()", Stage::run, step},
              [&] { state.replay.save(replay); });
  out.put_string(replay.bytes());
  state.counters.save(out);
  std::string bytes = out.take();
  bytes += sha256_hex(bytes);  // a truncated or altered file fails this
  write_file_atomic(file, bytes);
}

void read_checkpoint(const fs::path& file, const std::string& identity, const TrainingState& state) {
  if (!fs::exists(file)) throw BadInput(file.string() + ": no checkpoint to resume from");
  const std::string bytes = read_file(file);
  const std::string_view body = std::string_view(bytes).substr(0, bytes.size() - std::min(bytes.size(), kDigest));
  if (bytes.size() < kDigest || sha256_hex(body) != bytes.substr(body.size()))
    throw BadInput(file.string() + ": not an rle checkpoint, or truncated or corrupt");
  ByteReader in(body, file.string());
  if (in.get_string() != kMagic) throw BadInput(file.string() + ": not an rle checkpoint of this version");
  if (const auto written = in.get_string(); written != identity)
    throw BadInput(file.string() + ": written for another config or plugin version; checkpoint: " + written +
                   "; now: " + identity);
  const std::string from = "load() of " + file.string();
  plugin_call({Kind::network, state.plan.network.component->name, from, Stage::build}, [&] {
    try {
      read_networks(in, state);
    } catch (const c10::Error& e) {
      throw BadInput(file.string() + ": cannot restore the networks: " + e.what_without_backtrace());
    }
  });
  for (Generator* g : {&state.explore_stream, &state.replay_stream}) g->set_state(in.get<Pcg64::State>());
  const std::string replay = in.get_string();
  ByteReader replay_in(replay, file.string() + " (replay)");
  plugin_call({Kind::replay, state.plan.replay.component->name, from, Stage::build}, [&] {
    state.replay.load(replay_in);
    replay_in.finish();
  });
  state.counters.load(in);
  in.finish();
}

}  // namespace rle::engine
