// The engine's commands, each declared (options and all) by one of these. A new command is one
// more add_* call in cli/main.cpp and a function beside these.
#pragma once

#include "cli/command_line.hpp"

namespace rle::engine::cli {

void add_run_commands(CommandLine& cli);         // run, validate, render (cli/run_commands.cpp)
void add_plugins_command(CommandLine& cli);      // plugins (cli/plugins_command.cpp)
void add_experiment_commands(CommandLine& cli);  // sweep, study, eval, table, report (cli/experiment_commands.cpp)
void add_model_commands(CommandLine& cli);       // export, import (cli/model_commands.cpp)
void add_check_command(CommandLine& cli);        // check (cli/check_command.cpp)

}  // namespace rle::engine::cli
