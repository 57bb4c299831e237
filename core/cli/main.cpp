// vita: run, check, list and draw VITA pipelines. Each command lives in cmd_<name>.cpp.
#include "common.hpp"

#include <vita/abi.hpp>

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

Plugins are looked up in the pipeline's plugin_paths, then VITA_PLUGIN_PATH
(colon-separated), then the install directory next to this program.
)";

std::string main_help() {
  std::string text = "vita - run VITA coaching pipelines\n\nUsage:\n";
  for (const auto& c : commands()) text += std::string("  ") + c.synopsis + "\n";
  text += "  vita COMMAND --help\n  vita --version\n";
  return text + kExitCodes;
}

}  // namespace

int main(int argc, char** argv) {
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
    if (wants_help(args)) {
      std::cout << c.help;
      return kOk;
    }
    try {
      return c.run(args);
    } catch (const std::exception& e) {
      std::cerr << "vita: " << e.what() << "\n";
      return kInvalid;
    }
  }
  std::cerr << "vita: unknown command '" << name << "'\n\n" << main_help();
  return kUsage;
}
