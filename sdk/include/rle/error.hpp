// The errors of bad input, shared by the engine and plugins: what a user (or a config) gave cannot
// be used. The message is one line naming the file, key or plugin at fault; the engine prints it
// and exits with 2. A factory that throws anything refuses its config (exit 2 as well); any other
// exception from a component while a run goes on is a run-time failure (exit 1).
#pragma once

#include <stdexcept>
#include <string>

namespace rle {

// Base class of every bad-input error.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A config value is missing, unknown, of the wrong type or out of range. `key` is
// "table.key" (or "table" alone), so the engine can point at the value's place in the file.
class ConfigError : public Error {
 public:
  ConfigError(std::string key, const std::string& message) : Error(message), key_(std::move(key)) {}
  const std::string& key() const noexcept { return key_; }

 private:
  std::string key_;
};

// A plugin file cannot be used (not a plugin, wrong ABI or fingerprint) or a name is unknown.
class PluginError : public Error {
 public:
  using Error::Error;
};

// An environment was driven outside its contract (bad action, step before reset, ...).
class EnvironmentError : public Error {
 public:
  using Error::Error;
};

}  // namespace rle
