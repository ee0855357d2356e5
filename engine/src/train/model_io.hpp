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
#include <string_view>

#include "io/json.hpp"

namespace rle {
class QNetwork;
}  // namespace rle

namespace rle::engine {

// A model file proves it is whole by the SHA-256 of its bytes beside it, PATH.sha256 (the line
// `sha256sum` writes, so `sha256sum -c` checks it too).
std::filesystem::path digest_file(const std::filesystem::path& model);

// Writes the model, then its digest, each atomically; returns the digest.
std::string save_model(QNetwork& network, const std::filesystem::path& path);
// BadInput naming the file if its bytes do not match its digest; a model without one (written by an
// engine before digests) is read with a warning on stderr.
void verify_model(const std::filesystem::path& path);
// Verifies the file, then loads it: BadInput if it is no model of this network (names, shapes).
void load_model(QNetwork& network, const std::filesystem::path& path);

// {"n_parameters": N, "state_dict": {name: {"shape": [...], "values": [...]}}}, parameters and
// buffers in registration order.
std::string state_dict_json(QNetwork& network);
// Copies every tensor of `state_dict` (an object of name -> {shape, values}) into `network`.
// Names and shapes must match exactly, and every value be a finite float32; throws BadInput naming
// the first mismatch (a value by its tensor and index).
void load_state_dict(QNetwork& network, const Json& state_dict, const std::string& source);
// What `engine import` reads: export's document ({"state_dict": {...}, ...}) or the bare state dict.
void import_state_dict(QNetwork& network, std::string_view text, const std::string& source);

}  // namespace rle::engine
