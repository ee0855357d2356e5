// Error types shared by the engine and plugins. Every error the engine reports to a user is one
// of these; the message is one line and names the file, key or plugin at fault.
#pragma once

#include <stdexcept>
#include <string>

namespace rle {

// Base class: anything the engine can report as a one-line, user-facing failure.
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
