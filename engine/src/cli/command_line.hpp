// The `engine` command line, on CLI11. Each command is declared once, by an add_*_commands
// function (cli/commands.hpp): its summary, its description, and every option with its name,
// value name, help text and default, bound to the command's own options struct. CLI11 parses
// and prints help in rle's layout; its errors become one line of bad input (exit 2).
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

namespace rle::engine::cli {

class CommandLine {
 public:
  CommandLine();

  // Declares `engine NAME`. `summary` is its line in `engine --help`; `description` is what
  // `engine NAME --help` prints between the usage line and the options. Its options parse into
  // `*options`, which `run` gets once the command line is parsed; `run` returns the exit code.
  template <class Options>
  CLI::App& add(const std::string& name, const std::string& summary, const std::string& description,
                std::shared_ptr<Options> options, int (*run)(const Options&)) {
    CLI::App& command = add_command(name, summary, description);
    commands_.push_back({&command, [options, run] { return run(*options); }});
    return command;
  }

  // Parses argv and runs the command it names; returns the exit code. Throws BadInput for a bad
  // command line, and whatever the command throws.
  int run(int argc, char** argv);

 private:
  struct Command {
    CLI::App* app;
    std::function<int()> run;
  };
  CLI::App& add_command(const std::string& name, const std::string& summary, const std::string& description);
  std::string overview() const;
  [[noreturn]] void bad_command_line(const CLI::ParseError& error) const;

  CLI::App app_;
  std::vector<Command> commands_;
};

// "rle 0.2.0, SDK 0.2.0, plugin ABI 3": what `engine --version` and `engine plugins` begin with.
std::string versions();

// Options several commands take, each declared here once.

// The command's positional arguments, shown as `shown` (e.g. "CONFIG", "DIR..."); the command
// checks how many it got.
template <class T>
CLI::Option* add_positionals(CLI::App& command, std::vector<T>& values, const std::string& shown) {
  return command.add_option("arguments", values)->type_name(shown)->take_all();
}
// --plugin-path PATH, repeatable.
CLI::Option* add_plugin_path(CLI::App& command, std::vector<std::filesystem::path>& paths);
// --set TABLE.KEY=VALUE, repeatable: config overrides, applied in order.
CLI::Option* add_sets(CLI::App& command, std::vector<std::string>& sets);
// A repeatable option: each occurrence adds one value.
CLI::Option* add_repeatable(CLI::App& command, const std::string& name, std::vector<std::string>& values,
                            const std::string& value_name, const std::string& help);
// An integer option of at least `min` ("--seed must be an integer >= 0, got 'x'" otherwise). The
// first form shows the variable's value as the default; the second leaves it unset when absent.
template <class Int>
CLI::Option* add_count(CLI::App& command, const std::string& name, Int& value, std::int64_t min,
                       const std::string& value_name, const std::string& help);
CLI::Option* add_count(CLI::App& command, const std::string& name, std::optional<std::int64_t>& value, std::int64_t min,
                       const std::string& value_name, const std::string& help);

// An integer of at least `min`, checked before CLI11 converts it (so that "-1" is no uint64).
CLI::Validator at_least(std::int64_t min);

template <class Int>
CLI::Option* add_count(CLI::App& command, const std::string& name, Int& value, std::int64_t min,
                       const std::string& value_name, const std::string& help) {
  return command.add_option(name, value, help)->type_name(value_name)->check(at_least(min))->capture_default_str();
}

}  // namespace rle::engine::cli
