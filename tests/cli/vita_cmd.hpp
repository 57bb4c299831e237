// `vita` run as a user runs it, for the tests of tests/cli/.
#pragma once

#include <vita_test/process.hpp>

#include <string>

namespace vita::test {

// With `kill_after_s`, `timeout` ends a run that would otherwise wait forever; tests then
// assert on the exit status and the message, not on how long it took.
inline CommandResult vita_cmd(const std::string& args, unsigned kill_after_s = 0) {
  const std::string guard = kill_after_s ? "timeout -s KILL " + std::to_string(kill_after_s) + " " : "";
  return run_command("env VITA_PLUGIN_PATH= " + guard + shell_quote(VITA_EXE) + " " + args);
}

}  // namespace vita::test
