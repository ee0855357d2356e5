// libFuzzer target: bytes as the STATE_DICT.json of `engine import`, read by import_state_dict into
// a network as the command reads it: byte 0 (bit 0) picks a small MLP or the paper's TQN on
// CartPole, the rest is the JSON text (the corpus holds `engine export`'s documents of both).
//
// Read or refused as bad input (an rle::Error: exit 2, one line) is the only way an input may end;
// any other exception is a finding, as is a crash or a sanitizer report. A document that is read
// leaves every parameter finite, and exported again it is read to the same parameters.
#include <torch/torch.h>

#include <cmath>
#include <cstdint>
#include <memory>
#include <string>

#include "contracts/components.hpp"
#include "fuzz_support.hpp"
#include "rle/network.hpp"
#include "train/model_io.hpp"

using namespace rle;
using namespace rle::engine;

namespace {

constexpr const char* kTarget = "fuzz_import";

std::shared_ptr<QNetwork> networks[2];

std::shared_ptr<QNetwork> network(const std::string& config, const std::string& network_table) {
  return make_network(
      fuzz::plan_of(config, "extends = \"" RLE_FUZZ_CONFIG_DIR "/" + config + ".toml\"\n[network]\n" + network_table));
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  torch::set_num_threads(1);
  networks[0] = network("dqn_cartpole", "hidden_sizes = [8]\n");
  networks[1] =
      network("tqn_cartpole", "hidden_sizes = [8]\ndim_feedforward = 8\nencoder_layers = 1\ndecoder_layers = 1\n");
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return -1;
  QNetwork& net = *networks[data[0] & 1];
  const std::string_view text(reinterpret_cast<const char*>(data + 1), size - 1);
  bool read = false;
  fuzz::expect_read_or_refused(kTarget, [&] {
    import_state_dict(net, text, "state_dict.json");
    read = true;
  });
  if (!read) return 0;
  for (const auto& p : net.parameters())
    if (!torch::isfinite(p).all().item<bool>()) fuzz::finding(kTarget, "a parameter is not finite after the import");
  const std::string exported = state_dict_json(net);
  import_state_dict(net, exported, "exported");
  if (state_dict_json(net) != exported) fuzz::finding(kTarget, "the exported state dict imports to other parameters");
  return 0;
}
