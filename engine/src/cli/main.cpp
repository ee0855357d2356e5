// engine: the rle command line. A failure ends in one line on stderr and the exit code of its kind
// (errors.hpp): 2 for bad input, 1 for a run-time failure, 128 + signal when stopped.
#include <iostream>
#include <string>
#include <string_view>

#include <fmt/format.h>

#include "cli/command_line.hpp"
#include "cli/commands.hpp"
#include "errors.hpp"
#include "runtime/blas.hpp"
#include "runtime/stop.hpp"

using namespace rle::engine;

namespace {

// A message as one line: what it quotes of a damaged file (a cell, JSON's "last read") may hold
// line ends and other control characters, written escaped.
std::string one_line(std::string_view message) {
  std::string out;
  for (const char c : message) {
    const auto byte = static_cast<unsigned char>(c);
    if (c == '\n') out += "\\n";
    else if (c == '\r') out += "\\r";
    else if (byte < 0x20 || byte == 0x7f) out += fmt::format("\\x{:02x}", byte);
    else out += c;
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  select_blas_kernels(argv);
  install_stop_handlers();
  try {
    cli::CommandLine command_line;
    cli::add_run_commands(command_line);
    cli::add_plugins_command(command_line);
    cli::add_experiment_commands(command_line);
    cli::add_model_commands(command_line);
    cli::add_check_command(command_line);
    return command_line.run(argc, argv);
  } catch (const std::exception& e) {
    if (dynamic_cast<const Interrupted*>(&e)) std::cerr << "\n" << e.what() << "\n";
    else std::cerr << "error: " << one_line(e.what()) << "\n";
    return exit_code(e);
  } catch (...) {  // a plugin's, past every boundary that names the plugin (the trainer's, the factories')
    std::cerr << "error: a plugin threw something that is not a std::exception\n";
    return 1;
  }
}
