// vita: run, check, list and draw VITA pipelines. Each of its own commands lives in
// cmd_<name>.cpp; any other command NAME is the executable vita-NAME, found beside this one or
// on PATH and run in its place (tool_dispatch.cpp; docs/architecture.md: Commands).
#include "common.hpp"
#include "tool_dispatch.hpp"

#include <vita/abi.hpp>
#include <vita/core/signals.hpp>

#include <algorithm>
#include <iostream>
#include <string>

namespace {

using namespace vita::cli;

const char* kExitCodes = R"(
Exit codes:
  0  success (run: the tree succeeded, a node or a signal stopped the pipeline cleanly)
  1  the pipeline file is invalid or a node could not be created, configured or started
  2  wrong command-line usage
  3  run: the behaviour tree finished with FAILURE
  4  run: a node failed (on_failure = "stop") or did not stop within the deadline
  128+N  signal N (SIGHUP 129, SIGINT 130, SIGTERM 143) came before the pipeline started,
     or stopped say, transcribe or simulate; nothing more ran

SIGINT, SIGTERM and SIGHUP stop run, simulate, say and transcribe cleanly at any moment; a
closed stdout (vita run ... | head) is no signal: the console robot stops the session.

Plugins are looked up in the pipeline's plugin_paths, then VITA_PLUGIN_PATH
(colon-separated), then the install directory next to this program.
)";

std::string main_help() {
  std::string text = "vita - run VITA coaching pipelines\n\nUsage:\n";
  for (const auto& c : commands()) text += std::string("  ") + c.synopsis + "\n";
  text += "  vita COMMAND --help\n  vita --version\n";
  const auto tools = find_tools();
  if (!tools.empty()) {
    text += "\nCommands of their own executables (vita COMMAND runs vita-COMMAND):\n";
    std::size_t width = 0;
    for (const auto& t : tools) width = std::max(width, t.name.size());
    for (const auto& t : tools)
      text += "  vita " + t.name + std::string(width - t.name.size() + 2, ' ') + t.path.string() + "\n";
  }
  return text + kExitCodes;
}

}  // namespace

int main(int argc, char** argv) {
  // Before anything else, so that no thread ever has them unblocked: commands that run
  // pipelines take them synchronously (core/signals.hpp).
  vita::core::block_stop_signals();
  Args args(argv + 1, argv + argc);
  if (args.empty()) {
    std::cerr << main_help();
    return kUsage;
  }
  const std::string name = args.front();
  args.erase(args.begin());
  if (name == "--help" || name == "-h" || name == "help") {
    std::cout << main_help();
    return kOk;
  }
  if (name == "--version") {
    std::cout << "vita " << VITA_SDK_VERSION << " (plugin ABI " << VITA_ABI_VERSION << ")\n";
    return kOk;
  }
  for (const auto& c : commands())
    if (name == c.name) return run_command(c, args);
  if (const auto tool = find_tool(name)) return exec_tool(*tool, args);  // returns only if exec failed
  std::cerr << "vita: unknown command '" << name << "': " << where_tools_are_looked_for(name) << "\n\n" << main_help();
  return kUsage;
}
