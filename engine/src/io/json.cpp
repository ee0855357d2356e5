#include "io/json.hpp"

#include <nlohmann/json.hpp>

#include "errors.hpp"

namespace rle::engine {
namespace {

// nlohmann's message without its "[json.exception.parse_error.101] " tag.
std::string message_of(const nlohmann::json::exception& e) {
  const std::string what = e.what();
  const auto tag_end = what.find("] ");
  return tag_end == std::string::npos ? what : what.substr(tag_end + 2);
}

}  // namespace

Json parse_json(std::string_view text, const std::string& source) {
  try {
    return Json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw BadInput(source + ": malformed JSON: " + message_of(e));
  }
}

void read_json(const std::string& source, const std::function<void()>& read) {
  try {
    read();
  } catch (const nlohmann::json::exception& e) {
    throw BadInput(source + ": " + message_of(e));
  }
}

}  // namespace rle::engine
