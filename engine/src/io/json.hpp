// JSON: the engine's own writer for what it writes (summary.json, manifest.json, report.json), and
// nlohmann-json for the files it reads back (named-tensor state dicts, run summaries), where what a
// file lacks or holds of the wrong type is bad input naming the file, like a malformed file.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json_fwd.hpp>

namespace rle::engine {

// Objects keep the order of their members in the file (a summary read back lists its plugins as written).
using Json = nlohmann::ordered_json;

// A small streaming JSON writer: objects, arrays, and scalars with commas placed for you. Its
// layout (two-space indent, shortest round-trip numbers, non-finite numbers as null) is what
// summary.json has always looked like.
class JsonWriter {
 public:
  JsonWriter& begin_object(std::string_view key = {}) { return open(key, '{'); }
  JsonWriter& end_object() { return close('}'); }
  JsonWriter& begin_array(std::string_view key = {}) { return open(key, '['); }
  JsonWriter& end_array() { return close(']'); }
  JsonWriter& field(std::string_view key, std::string_view value);
  JsonWriter& field(std::string_view key, const char* value) { return field(key, std::string_view(value)); }
  JsonWriter& field(std::string_view key, const std::string& value) { return field(key, std::string_view(value)); }
  JsonWriter& field(std::string_view key, double value);
  JsonWriter& field(std::string_view key, std::int64_t value);
  JsonWriter& field(std::string_view key, bool value);
  JsonWriter& element(double value);
  const std::string& str() const { return out_; }

 private:
  void prefix(std::string_view key);
  JsonWriter& open(std::string_view key, char bracket);
  JsonWriter& close(char bracket);
  std::string out_;
  std::vector<bool> first_;  // per open container: nothing written yet
};

// Parses `text`; throws BadInput("<source>: malformed JSON: ...") on malformed input.
Json parse_json(std::string_view text, const std::string& source);

// A member that must be a whole number: nlohmann-json's get<std::int64_t>() casts a float (`1e40`:
// undefined behaviour) where these throw its type_error, which read_json names the file for.
std::int64_t integer(const Json& j);
std::uint64_t unsigned_integer(const Json& j);

// Runs `read`, which looks into a document from `source` (at(), get<T>()): a missing member or a
// value of another type becomes BadInput("<source>: ...") instead of nlohmann's exception.
void read_json(const std::string& source, const std::function<void()>& read);

}  // namespace rle::engine
