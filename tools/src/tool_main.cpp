// main() of every vita-<command> tool: the one command its cmd_<command>.cpp registers, run
// as `vita` ran it when it was built in (the same signals, --help, messages and exit codes).
// `vita <command> ARGS` finds the tool and execs it with ARGS (core/cli/tool_dispatch.hpp).
#include "common.hpp"

#include <vita/core/signals.hpp>

#include <cstdlib>
#include <iostream>

int main(int argc, char** argv) {
  // Before anything else, so that no thread ever has them unblocked: commands that run
  // pipelines take them synchronously (core/signals.hpp).
  vita::core::block_stop_signals();
  const auto& commands = vita::cli::commands();
  if (commands.size() != 1) {
    std::cerr << "vita: this tool was built with " << commands.size() << " commands instead of one\n";
    return EXIT_FAILURE;
  }
  return vita::cli::run_command(commands.front(), vita::cli::Args(argv + 1, argv + argc));
}
