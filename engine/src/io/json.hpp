// The JSON files rle reads back (named-tensor state dicts, run summaries), on nlohmann-json. What a
// file lacks or holds of the wrong type is bad input naming the file, like a malformed file.
#pragma once

#include <functional>
#include <string>
#include <string_view>

#include <nlohmann/json_fwd.hpp>

namespace rle::engine {

using Json = nlohmann::json;

// Parses `text`; throws BadInput("<source>: malformed JSON: ...") on malformed input.
Json parse_json(std::string_view text, const std::string& source);

// Runs `read`, which looks into a document from `source` (at(), get<T>()): a missing member or a
// value of another type becomes BadInput("<source>: ...") instead of nlohmann's exception.
void read_json(const std::string& source, const std::function<void()>& read);

}  // namespace rle::engine
