// How an engine command fails, and the exit code of each outcome. Code that fails throws one of
// the three; cli/main.cpp prints its message as one line and exits with exit_code(), the one place
// that maps them.
//
//   BadInput     exit 2: what the user gave cannot be used: a config file, table, key or value, a
//                plugin or plugin file, a command-line option, a file or directory that is missing
//                or cannot be created or read, a checkpoint or model that is truncated or belongs
//                to another config. The SDK's errors (rle::Error and its ConfigError, PluginError,
//                EnvironmentError, which plugins throw too) are bad input as well: BadInput is one.
//   RunFailure   exit 1: a run that has started cannot go on: a plugin breaking its contract
//                mid-run, a non-finite loss, an output that cannot be written (a full disk: the last
//                checkpoint is kept). Any other exception (std::bad_alloc, a LibTorch error) counts
//                as one too.
//   Interrupted  exit 128 + signal: SIGINT or SIGTERM stopped the run after it wrote a checkpoint.
#pragma once

#include <stdexcept>
#include <string>

#include "rle/error.hpp"

namespace rle::engine {

class BadInput : public Error {
 public:
  using Error::Error;
};

class RunFailure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Interrupted : public std::runtime_error {
 public:
  Interrupted(int signal, const std::string& message) : std::runtime_error(message), signal_(signal) {}
  int signal() const { return signal_; }

 private:
  int signal_;
};

inline int exit_code(const std::exception& e) {
  if (const auto* interrupted = dynamic_cast<const Interrupted*>(&e)) return 128 + interrupted->signal();
  if (dynamic_cast<const Error*>(&e)) return 2;
  return 1;
}

}  // namespace rle::engine
