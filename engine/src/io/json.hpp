// A small JSON reader (RFC 8259 values; numbers as double) for the files rle reads back:
// named-tensor state dicts, run summaries.
#pragma once

#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace rle::engine {

struct Json {
  using Array = std::vector<Json>;
  using Object = std::map<std::string, Json>;
  std::variant<std::nullptr_t, bool, double, std::string, Array, Object> value;

  bool is_object() const { return std::holds_alternative<Object>(value); }
  const Object& object() const;
  const Array& array() const;
  double number() const;
  const std::string& string() const;
  // The member `key` of an object; throws rle::Error naming it when absent.
  const Json& at(const std::string& key) const;
};

// Parses `text`; throws rle::Error("<source>: ... at offset N") on malformed input.
Json parse_json(std::string_view text, const std::string& source);

}  // namespace rle::engine
