// Config values as plugins see them. A component declares its keys (name, default, one-line doc,
// allowed range); the engine binds the user's TOML table against that declaration before any
// training starts, so a plugin only ever reads validated values through ConfigView.
// No toml++ type crosses this interface.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace rle {

using IntList = std::vector<std::int64_t>;
using Value = std::variant<bool, std::int64_t, double, std::string, IntList>;

enum class ValueType { boolean, integer, real, string, int_list };

ValueType type_of(const Value& value);
std::string_view type_name(ValueType type);
// The value as it would be written in TOML (strings quoted, floats always with '.' or 'e').
std::string to_toml(const Value& value);

// One declared config key: its default fixes its type.
class Key {
 public:
  Key(std::string name, Value default_value, std::string doc);

  Key& min(double bound);           // value >= bound (for lists: every element)
  Key& max(double bound);           // value <= bound
  Key& greater_than(double bound);  // value > bound
  Key& one_of(std::vector<std::string> choices);

  const std::string& name() const { return name_; }
  const Value& default_value() const { return default_; }
  ValueType type() const { return type_of(default_); }
  const std::string& doc() const { return doc_; }
  // "in [0, 1]", "> 0", "one of mse, huber" or "" when anything of the type goes.
  std::string constraint() const;
  // Converts `given` to this key's type (an integer is accepted for a real key) and checks the
  // constraint; throws ConfigError naming `table.name`.
  Value check(std::string_view table, const Value& given) const;

 private:
  std::string name_;
  Value default_;
  std::string doc_;
  std::optional<double> min_, max_, greater_than_;
  std::vector<std::string> choices_;
};

using Keys = std::vector<Key>;

// The validated values of one config table, defaults filled in.
class ConfigView {
 public:
  ConfigView() = default;
  // Checks `given` against `keys` (unknown keys with a "did you mean", types, ranges) and throws
  // ConfigError on the first problem.
  ConfigView(std::string table, const Keys& keys, const std::map<std::string, Value>& given);

  const std::string& table() const { return table_; }
  bool get_bool(std::string_view key) const;
  std::int64_t get_int(std::string_view key) const;
  double get_double(std::string_view key) const;
  const std::string& get_string(std::string_view key) const;
  const IntList& get_ints(std::string_view key) const;
  // Every declared key with its value, in declaration order.
  const std::vector<std::pair<std::string, Value>>& values() const { return values_; }

 private:
  const Value& at(std::string_view key, ValueType type) const;

  std::string table_;
  std::vector<std::pair<std::string, Value>> values_;
};

// The candidate closest to `name` by edit distance, if it is close enough to be a likely typo.
std::optional<std::string> closest_match(std::string_view name, const std::vector<std::string>& candidates);
// " (did you mean 'x'?)" or "".
std::string did_you_mean(std::string_view name, const std::vector<std::string>& candidates);

}  // namespace rle
