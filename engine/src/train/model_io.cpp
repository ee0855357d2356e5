#include "train/model_io.hpp"

#include <torch/serialize.h>
#include <torch/torch.h>

#include <cmath>
#include <cstdio>
#include <sstream>

#include <nlohmann/json.hpp>

#include <fmt/format.h>

#include "contracts/components.hpp"
#include "errors.hpp"
#include "io/files.hpp"
#include "io/sha256.hpp"
#include "rle/environment.hpp"
#include "rle/network.hpp"

namespace rle::engine {
namespace {

// Parameters then buffers, each in registration order: PyTorch's state_dict order.
std::vector<std::pair<std::string, torch::Tensor>> named_tensors(QNetwork& network) {
  std::vector<std::pair<std::string, torch::Tensor>> out;
  for (const auto& p : network.named_parameters()) out.emplace_back(p.key(), p.value());
  for (const auto& b : network.named_buffers()) out.emplace_back(b.key(), b.value());
  return out;
}

std::string shape_text(c10::IntArrayRef shape) {
  std::string out = "[";
  for (std::size_t i = 0; i < shape.size(); ++i) out += (i ? ", " : "") + std::to_string(shape[i]);
  return out + "]";
}

}  // namespace

std::filesystem::path digest_file(const std::filesystem::path& model) { return model.string() + ".sha256"; }

std::string save_model(QNetwork& network, const std::filesystem::path& path) {
  torch::serialize::OutputArchive archive;
  network.save(archive);
  std::ostringstream stream;
  archive.save_to(stream);
  const std::string bytes = stream.str(), digest = sha256_hex(bytes);
  write_file_atomic(path, bytes);
  write_file_atomic(digest_file(path), digest + "  " + path.filename().string() + "\n");
  return digest;
}

void verify_model(const std::filesystem::path& path) {
  if (!std::filesystem::is_regular_file(path)) throw BadInput(path.string() + ": no such model file");
  const auto record = digest_file(path);
  if (!std::filesystem::exists(record)) {
    std::fprintf(stderr, "warning: %s has no SHA-256 beside it (%s; a model of an engine before them): not verified\n",
                 path.string().c_str(), record.filename().string().c_str());
    return;
  }
  const std::string line = read_file(record);
  if (line.size() < 64 || line.substr(0, 64) != sha256_file(path))
    throw BadInput(path.string() + ": its bytes do not match its SHA-256 (" + record.filename().string() +
                   "): the file is damaged or was changed since the engine wrote it");
}

void load_model(QNetwork& network, const std::filesystem::path& path) {
  verify_model(path);
  try {
    torch::serialize::InputArchive archive;
    archive.load_from(path.string());
    network.load(archive);
  } catch (const c10::Error& e) {
    throw BadInput(path.string() + ": not a model file for this network: " + e.what_without_backtrace());
  }
}

std::string state_dict_json(QNetwork& network) {
  std::string out = fmt::format("{{\"n_parameters\": {}, \"state_dict\": {{", parameter_count(network));
  bool first = true;
  for (const auto& [name, tensor] : named_tensors(network)) {
    auto t = tensor.detach().to(torch::kFloat32).contiguous();
    out += fmt::format("{}\n  \"{}\": {{\"shape\": {}, \"values\": [", first ? "" : ",", name, shape_text(t.sizes()));
    const float* data = t.data_ptr<float>();
    for (std::int64_t i = 0; i < t.numel(); ++i) out += fmt::format("{}{}", i ? ", " : "", data[i]);
    out += "]}";
    first = false;
  }
  return out + "\n}}\n";
}

void load_state_dict(QNetwork& network, const Json& state_dict, const std::string& source) {
  if (!state_dict.is_object()) throw BadInput(source + ": the state dict is not a JSON object");
  auto tensors = named_tensors(network);
  for (const auto& [name, entry] : state_dict.items())
    if (std::none_of(tensors.begin(), tensors.end(), [&key = name](const auto& t) { return t.first == key; }))
      throw BadInput(source + ": unexpected tensor '" + name + "' for this network");
  torch::NoGradGuard no_grad;
  for (auto& named : tensors) {
    const std::string& name = named.first;  // not a structured binding: the lambda below captures it
    torch::Tensor& tensor = named.second;
    auto it = state_dict.find(name);
    if (it == state_dict.end()) throw BadInput(source + ": missing tensor '" + name + "'");
    std::vector<std::int64_t> shape;
    std::vector<float> data;
    read_json(source, [&] {
      const auto& dims = it->at("shape");
      if (!dims.is_array()) throw BadInput(source + ": tensor '" + name + "' has a shape that is not an array");
      for (const auto& d : dims) {
        if (!d.is_number_integer() || d.get<std::int64_t>() < 0)
          throw BadInput(source + ": tensor '" + name + "' has a dimension " + d.dump() + ", not a whole number >= 0");
        shape.push_back(d.get<std::int64_t>());
      }
      if (c10::IntArrayRef(shape) != tensor.sizes())
        throw BadInput(source + ": tensor '" + name + "' has shape " + shape_text(shape) + ", the network's is " +
                       shape_text(tensor.sizes()));
      const auto& values = it->at("values");
      if (!values.is_array() || static_cast<std::int64_t>(values.size()) != tensor.numel())
        throw BadInput(source + ": tensor '" + name + "' has " + std::to_string(values.size()) + " values, expected " +
                       std::to_string(tensor.numel()));
      data.reserve(values.size());
      for (const auto& v : values) {
        data.push_back(static_cast<float>(v.get<double>()));
        if (!std::isfinite(data.back()))
          throw BadInput(source + ": tensor '" + name + "' value " + std::to_string(data.size() - 1) + " (" + v.dump() +
                         ") is not a finite float32");
      }
    });
    tensor.copy_(torch::from_blob(data.data(), tensor.sizes(), torch::kFloat32));
  }
}

void import_state_dict(QNetwork& network, std::string_view text, const std::string& source) {
  const Json document = parse_json(text, source);
  if (!document.is_object()) throw BadInput(source + ": expected a JSON object");
  const auto it = document.find("state_dict");
  load_state_dict(network, it != document.end() ? *it : document, source);
}

}  // namespace rle::engine
