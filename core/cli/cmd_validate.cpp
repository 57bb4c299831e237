// `vita validate`
#include "common.hpp"

#include <iostream>

namespace vita::cli {
namespace {

using namespace vita::core;

const char* kValidateHelp = R"(vita validate FILE... [--robot NAME] [--set KEY=VALUE ...]

Checks each pipeline file and the plugins it names without starting anything, and prints
every problem as FILE:LINE:COLUMN: error: KEY: MESSAGE. Prints "FILE: ok" for a good file.
--set overrides and --robot (the same as --set pipeline.robot=NAME) apply to every file, as
with `vita run`.

Exit codes: 0 all files are valid, 1 at least one is not, 2 usage.
)";

int cmd_validate(const Args& args) {
  std::vector<std::string> files, overrides;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--set" || args[i] == "--robot") {
      if (i + 1 >= args.size()) return usage_error(args[i] + " needs a value", kValidateHelp);
      ++i;
      overrides.push_back(args[i - 1] == "--set" ? args[i] : "pipeline.robot=" + toml_string(args[i]));
    } else if (args[i].rfind("--", 0) == 0) {
      return usage_error("unknown option " + args[i], kValidateHelp);
    } else {
      files.push_back(args[i]);
    }
  }
  if (files.empty()) return usage_error("vita validate needs at least one file", kValidateHelp);
  int code = kOk;
  for (const auto& file : files) {
    Checked c = check(file, overrides);
    if (c.ok()) {
      std::cout << file << ": ok\n";
    } else {
      print_errors(c.all_errors());
      code = kInvalid;
    }
  }
  return code;
}

const CommandRegistration registration({"validate", "vita validate FILE... [--robot NAME] [--set KEY=VALUE ...]",
                                        kValidateHelp, &cmd_validate});

}  // namespace
}  // namespace vita::cli
