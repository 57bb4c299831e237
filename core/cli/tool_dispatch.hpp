// `vita NAME` for a command that is not vita's own: the executable vita-NAME, as git runs
// git-NAME. Looked for beside this executable first (the build's bin/, an install's bin/),
// then in each folder of PATH, so a lab or a plugin adds a command without rebuilding vita.
#pragma once

#include "common.hpp"

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace vita::cli {

struct Tool {
  std::string name;            // "face" for vita-face
  std::filesystem::path path;  // the executable
};

// The executable `vita NAME` runs, if there is one; none for a name that is not a plain word
// (a '/' or a leading '-' would reach outside the folders looked in).
std::optional<Tool> find_tool(const std::string& name);
// Every vita-NAME found, each name once (the first found, as find_tool chooses), sorted.
std::vector<Tool> find_tools();
// "no vita-NAME beside vita (DIR) or on PATH (DIRS)": where find_tool looked, for a message.
std::string where_tools_are_looked_for(const std::string& name);
// Replaces this process with the tool, given `args`; returns (an exit code, after saying why)
// only if it could not be started.
int exec_tool(const Tool& tool, const Args& args);

}  // namespace vita::cli
