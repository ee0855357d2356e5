#include "io/json.hpp"

#include <charconv>
#include <cstdlib>

#include "errors.hpp"

namespace rle::engine {
namespace {

class Parser {
 public:
  Parser(std::string_view text, const std::string& source) : text_(text), source_(source) {}

  Json document() {
    Json v = value();
    skip_space();
    if (pos_ != text_.size()) fail("trailing characters");
    return v;
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw BadInput(source_ + ": malformed JSON: " + what + " at offset " + std::to_string(pos_));
  }
  void skip_space() {
    while (pos_ < text_.size() && (text_[pos_] == ' ' || text_[pos_] == '\n' || text_[pos_] == '\r' || text_[pos_] == '\t'))
      ++pos_;
  }
  bool consume(char c) {
    skip_space();
    if (pos_ < text_.size() && text_[pos_] == c) return ++pos_, true;
    return false;
  }
  void expect(char c) {
    if (!consume(c)) fail(std::string("expected '") + c + "'");
  }
  bool literal(std::string_view word) {
    if (text_.substr(pos_, word.size()) == word) return pos_ += word.size(), true;
    return false;
  }

  Json value() {
    if (++depth_ > 256) fail("nesting too deep");
    skip_space();
    if (pos_ >= text_.size()) fail("unexpected end");
    Json out;
    const char c = text_[pos_];
    if (c == '{') {
      ++pos_;
      Json::Object object;
      if (!consume('}')) {
        do {
          skip_space();
          std::string key = string();
          expect(':');
          object[std::move(key)] = value();
        } while (consume(','));
        expect('}');
      }
      out.value = std::move(object);
    } else if (c == '[') {
      ++pos_;
      Json::Array array;
      if (!consume(']')) {
        do array.push_back(value());
        while (consume(','));
        expect(']');
      }
      out.value = std::move(array);
    } else if (c == '"') {
      out.value = string();
    } else if (literal("true")) {
      out.value = true;
    } else if (literal("false")) {
      out.value = false;
    } else if (literal("null")) {
      out.value = nullptr;
    } else {
      out.value = number();
    }
    --depth_;
    return out;
  }

  double number() {
    const std::size_t start = pos_;
    while (pos_ < text_.size() && std::string_view("+-0123456789.eE").find(text_[pos_]) != std::string_view::npos) ++pos_;
    double x = 0;
    const auto [end, ec] = std::from_chars(text_.data() + start, text_.data() + pos_, x);
    if (start == pos_ || ec != std::errc() || end != text_.data() + pos_) {
      pos_ = start;
      fail("invalid value");
    }
    return x;
  }

  std::string string() {
    if (pos_ >= text_.size() || text_[pos_] != '"') fail("expected a string");
    ++pos_;
    std::string out;
    while (true) {
      if (pos_ >= text_.size()) fail("unterminated string");
      const char c = text_[pos_++];
      if (c == '"') return out;
      if (c != '\\') {
        out += c;
        continue;
      }
      if (pos_ >= text_.size()) fail("unterminated string");
      const char e = text_[pos_++];
      switch (e) {
        case '"': case '\\': case '/': out += e; break;
        case 'n': out += '\n'; break;
        case 't': out += '\t'; break;
        case 'r': out += '\r'; break;
        case 'b': out += '\b'; break;
        case 'f': out += '\f'; break;
        case 'u': {
          if (pos_ + 4 > text_.size()) fail("bad \\u escape");
          const unsigned code = std::strtoul(std::string(text_.substr(pos_, 4)).c_str(), nullptr, 16);
          pos_ += 4;
          if (code < 0x80) out += static_cast<char>(code);
          else if (code < 0x800) out += static_cast<char>(0xC0 | (code >> 6)), out += static_cast<char>(0x80 | (code & 0x3F));
          else
            out += static_cast<char>(0xE0 | (code >> 12)), out += static_cast<char>(0x80 | ((code >> 6) & 0x3F)),
                out += static_cast<char>(0x80 | (code & 0x3F));
          break;
        }
        default: fail("bad escape");
      }
    }
  }

  std::string_view text_;
  const std::string& source_;
  std::size_t pos_ = 0;
  int depth_ = 0;
};

template <class T>
const T& get(const Json& j, const char* what) {
  if (const T* v = std::get_if<T>(&j.value)) return *v;
  throw BadInput(std::string("JSON value is not ") + what);
}

}  // namespace

const Json::Object& Json::object() const { return get<Object>(*this, "an object"); }
const Json::Array& Json::array() const { return get<Array>(*this, "an array"); }
double Json::number() const { return get<double>(*this, "a number"); }
const std::string& Json::string() const { return get<std::string>(*this, "a string"); }

const Json& Json::at(const std::string& key) const {
  const auto& o = object();
  auto it = o.find(key);
  if (it == o.end()) throw BadInput("JSON object has no member '" + key + "'");
  return it->second;
}

Json parse_json(std::string_view text, const std::string& source) { return Parser(text, source).document(); }

}  // namespace rle::engine
