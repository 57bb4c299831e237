// vita: run, check, list and draw VITA pipelines. Each command lives in cmd_<name>.cpp.
#include "common.hpp"

#include <vita/abi.hpp>
#include <vita/core/runtime.hpp>
#include <vita/core/signals.hpp>

#include <cstdio>
#include <cstdlib>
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
  return text + kExitCodes;
}

// A node abandoned at its stop deadline may still run: returning from main would destroy
// static objects (its plugin's too) under it, so the process ends without that.
int end_process(int code) {
  if (vita::core::running_node_threads() == 0) return code;
  std::cout << std::flush;
  std::cerr << std::flush;
  std::fflush(nullptr);
  std::_Exit(code);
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
  for (const auto& c : commands()) {
    if (name != c.name) continue;
    if (!c.runs_pipelines) vita::core::unblock_stop_signals();
    if (wants_help(args)) {
      std::cout << c.help;
      return kOk;
    }
    try {
      return end_process(c.run(args));
    } catch (const vita::core::Interrupted& e) {
      return end_process(interrupted(e));
    } catch (const std::exception& e) {
      std::cerr << "vita: " << e.what() << "\n";
      return end_process(kInvalid);
    }
  }
  std::cerr << "vita: unknown command '" << name << "'\n\n" << main_help();
  return kUsage;
}
