// engine: the rle command line. A failure ends in one line on stderr and the exit code of its kind
// (errors.hpp): 2 for bad input, 1 for a run-time failure, 128 + signal when stopped.
#include <signal.h>

#include <iostream>

#include "cli/command_line.hpp"
#include "cli/commands.hpp"
#include "errors.hpp"
#include "runtime/blas.hpp"
#include "train/trainer.hpp"

using namespace rle::engine;

int main(int argc, char** argv) {
  select_blas_kernels(argv);
  // A first SIGINT/SIGTERM asks the trainer to checkpoint and stop; a second one ends it at once.
  for (int signal : {SIGINT, SIGTERM}) {
    struct sigaction action {};
    action.sa_handler = [](int s) { request_stop(s); };
    action.sa_flags = SA_RESETHAND;
    sigemptyset(&action.sa_mask);
    sigaction(signal, &action, nullptr);
  }
  try {
    cli::CommandLine command_line;
    cli::add_run_commands(command_line);
    cli::add_plugins_command(command_line);
    cli::add_experiment_commands(command_line);
    cli::add_model_commands(command_line);
    return command_line.run(argc, argv);
  } catch (const std::exception& e) {
    if (dynamic_cast<const Interrupted*>(&e)) std::cerr << "\n" << e.what() << "\n";
    else std::cerr << "error: " << e.what() << "\n";
    return exit_code(e);
  }
}
