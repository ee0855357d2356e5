#include "rle/config.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <numeric>

#include "rle/error.hpp"

namespace rle {
namespace {

std::string format_double(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);  // shortest round-trip form
  std::string s(buf, end);
  if (s.find_first_of(".e") == std::string::npos) s += ".0";
  return s;
}

std::string format_bound(double v) {
  if (v == std::floor(v) && std::abs(v) < 1e15) return std::to_string(static_cast<long long>(v));
  return format_double(v);
}

std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  std::iota(row.begin(), row.end(), 0);
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

}  // namespace

ValueType type_of(const Value& value) { return static_cast<ValueType>(value.index()); }

std::string_view type_name(ValueType type) {
  switch (type) {
    case ValueType::boolean: return "a boolean";
    case ValueType::integer: return "an integer";
    case ValueType::real: return "a number";
    case ValueType::string: return "a string";
    case ValueType::int_list: return "a list of integers";
  }
  return "?";
}

std::string to_toml(const Value& value) {
  struct Visitor {
    std::string operator()(bool b) const { return b ? "true" : "false"; }
    std::string operator()(std::int64_t i) const { return std::to_string(i); }
    std::string operator()(double d) const { return format_double(d); }
    std::string operator()(const std::string& s) const {
      std::string out = "\"";
      for (char c : s) {
        const auto u = static_cast<unsigned char>(c);
        if (c == '"' || c == '\\') {
          out += '\\';
          out += c;
        } else if (u < 0x20 || u == 0x7f) {  // a TOML basic string takes no raw control character but tab
          char escaped[8];
          std::snprintf(escaped, sizeof escaped, "\\u%04X", u);
          out += escaped;
        } else {
          out += c;
        }
      }
      return out + "\"";
    }
    std::string operator()(const IntList& list) const {
      std::string out = "[";
      for (std::size_t i = 0; i < list.size(); ++i) {
        if (i) out += ", ";
        out += std::to_string(list[i]);
      }
      return out + "]";
    }
  };
  return std::visit(Visitor{}, value);
}

Key::Key(std::string name, Value default_value, std::string doc)
    : name_(std::move(name)), default_(std::move(default_value)), doc_(std::move(doc)) {}

Key& Key::min(double bound) {
  min_ = bound;
  return *this;
}
Key& Key::max(double bound) {
  max_ = bound;
  return *this;
}
Key& Key::greater_than(double bound) {
  greater_than_ = bound;
  return *this;
}
Key& Key::one_of(std::vector<std::string> choices) {
  choices_ = std::move(choices);
  return *this;
}

std::string Key::constraint() const {
  if (!choices_.empty()) {
    std::string out = "one of ";
    for (std::size_t i = 0; i < choices_.size(); ++i) {
      if (i) out += ", ";
      out += choices_[i];
    }
    return out;
  }
  std::string lower = greater_than_ ? "(" + format_bound(*greater_than_) : min_ ? "[" + format_bound(*min_) : "";
  if (!lower.empty() && max_) return "in " + lower + ", " + format_bound(*max_) + "]";
  if (greater_than_) return "> " + format_bound(*greater_than_);
  if (min_) return ">= " + format_bound(*min_);
  if (max_) return "<= " + format_bound(*max_);
  return "";
}

Value Key::check(std::string_view table, const Value& given) const {
  const std::string where = std::string(table) + "." + name_;
  Value value = given;
  if (type() == ValueType::real && type_of(given) == ValueType::integer)
    value = static_cast<double>(std::get<std::int64_t>(given));
  if (type_of(value) != type())
    throw ConfigError(where, where + " must be " + std::string(type_name(type())) + ", got " +
                                 std::string(type_name(type_of(given))) + " " + to_toml(given));

  auto in_range = [&](double x) {
    return !std::isnan(x) && (!min_ || x >= *min_) && (!max_ || x <= *max_) && (!greater_than_ || x > *greater_than_);
  };
  auto fail = [&]() -> Value {
    throw ConfigError(where, where + " = " + to_toml(given) + " is out of range: must be " + constraint());
  };
  if (const auto* i = std::get_if<std::int64_t>(&value); i && !in_range(static_cast<double>(*i))) fail();
  if (const auto* d = std::get_if<double>(&value); d && (!std::isfinite(*d) || !in_range(*d))) fail();
  if (const auto* list = std::get_if<IntList>(&value))
    for (auto x : *list)
      if (!in_range(static_cast<double>(x))) fail();
  if (const auto* s = std::get_if<std::string>(&value);
      s && !choices_.empty() && std::find(choices_.begin(), choices_.end(), *s) == choices_.end())
    fail();
  return value;
}

ConfigView::ConfigView(std::string table, const Keys& keys, const std::map<std::string, Value>& given)
    : table_(std::move(table)) {
  std::vector<std::string> names;
  for (const auto& key : keys) names.push_back(key.name());
  for (const auto& [name, value] : given)
    if (std::find(names.begin(), names.end(), name) == names.end())
      throw ConfigError(table_ + "." + name, "unknown key " + table_ + "." + name + did_you_mean(name, names));
  for (const auto& key : keys) {
    auto it = given.find(key.name());
    values_.emplace_back(key.name(), it == given.end() ? key.default_value() : key.check(table_, it->second));
  }
}

const Value& ConfigView::at(std::string_view key, ValueType type) const {
  for (const auto& [name, value] : values_)
    if (name == key) {
      if (type_of(value) != type)
        throw ConfigError(table_ + "." + std::string(key), "plugin bug: " + table_ + "." + std::string(key) +
                                                               " is declared as " +
                                                               std::string(type_name(type_of(value))));
      return value;
    }
  throw ConfigError(table_ + "." + std::string(key),
                    "plugin bug: " + table_ + "." + std::string(key) + " was read but never declared");
}

bool ConfigView::get_bool(std::string_view key) const { return std::get<bool>(at(key, ValueType::boolean)); }
std::int64_t ConfigView::get_int(std::string_view key) const {
  return std::get<std::int64_t>(at(key, ValueType::integer));
}
double ConfigView::get_double(std::string_view key) const { return std::get<double>(at(key, ValueType::real)); }
const std::string& ConfigView::get_string(std::string_view key) const {
  return std::get<std::string>(at(key, ValueType::string));
}
const IntList& ConfigView::get_ints(std::string_view key) const {
  return std::get<IntList>(at(key, ValueType::int_list));
}

std::optional<std::string> closest_match(std::string_view name, const std::vector<std::string>& candidates) {
  std::optional<std::string> best;
  std::size_t best_distance = std::max<std::size_t>(2, name.size() / 3) + 1;
  for (const auto& c : candidates) {
    std::size_t d = edit_distance(name, c);
    if (d < best_distance) {
      best_distance = d;
      best = c;
    }
  }
  return best;
}

std::string did_you_mean(std::string_view name, const std::vector<std::string>& candidates) {
  auto match = closest_match(name, candidates);
  return match ? " (did you mean '" + *match + "'?)" : "";
}

}  // namespace rle
