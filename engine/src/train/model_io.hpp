// Networks' model files, and their exchange form.
//
// Model files (model_best.pt, model_final.pt) are LibTorch archives: what torch::save writes,
// loadable by LibTorch and by PyTorch's torch.jit.load. For exchange with PyTorch the engine
// exports and imports the named-tensor JSON form of data/networks: PyTorch
// parameter names, shapes and row-major float32 values in round-trip precision. Python reads it
// with nothing but json and torch, it is diffable, and it is the form the parity tests load.
#pragma once

#include <filesystem>
#include <memory>
#include <string>

#include "io/json.hpp"

namespace rle {
class QNetwork;
}  // namespace rle

namespace rle::engine {

std::int64_t parameter_count(QNetwork& network);

void save_model(QNetwork& network, const std::filesystem::path& path);  // atomic
void load_model(QNetwork& network, const std::filesystem::path& path);

// {"n_parameters": N, "state_dict": {name: {"shape": [...], "values": [...]}}}, parameters and
// buffers in registration order.
std::string state_dict_json(QNetwork& network);
// Copies every tensor of `state_dict` (an object of name -> {shape, values}) into `network`.
// Names and shapes must match exactly; throws BadInput naming the first mismatch.
void load_state_dict(QNetwork& network, const Json& state_dict, const std::string& source);

}  // namespace rle::engine
