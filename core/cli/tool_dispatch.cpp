#include "tool_dispatch.hpp"

#include <unistd.h>

#include <vita/core/signals.hpp>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <iostream>

namespace vita::cli {

namespace fs = std::filesystem;

namespace {

constexpr const char* kPrefix = "vita-";

fs::path own_directory() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::path() : exe.parent_path();
}

// PATH's folders in order. An empty entry means the working directory to a shell; it is
// skipped here, so that a command is never picked up from wherever vita happens to be run.
std::vector<fs::path> path_directories() {
  std::vector<fs::path> dirs;
  const char* path = std::getenv("PATH");
  if (!path) return dirs;
  std::string rest = path;
  for (std::size_t start = 0; start <= rest.size();) {
    const std::size_t end = std::min(rest.find(':', start), rest.size());
    if (end > start) dirs.emplace_back(rest.substr(start, end - start));
    start = end + 1;
  }
  return dirs;
}

std::vector<fs::path> search_directories() {
  std::vector<fs::path> dirs;
  if (const fs::path own = own_directory(); !own.empty()) dirs.push_back(own);
  for (auto& d : path_directories()) dirs.push_back(std::move(d));
  return dirs;
}

bool is_executable_file(const fs::path& file) {
  std::error_code ec;
  return fs::is_regular_file(file, ec) && ::access(file.c_str(), X_OK) == 0;
}

bool plain_name(const std::string& name) {
  return !name.empty() && name.front() != '-' && name.find('/') == std::string::npos;
}

}  // namespace

std::optional<Tool> find_tool(const std::string& name) {
  if (!plain_name(name)) return std::nullopt;
  for (const auto& dir : search_directories()) {
    const fs::path candidate = dir / (kPrefix + name);
    if (is_executable_file(candidate)) return Tool{name, candidate};
  }
  return std::nullopt;
}

std::vector<Tool> find_tools() {
  std::vector<Tool> found;
  const std::string prefix = kPrefix;
  for (const auto& dir : search_directories()) {
    std::error_code ec;
    for (auto it = fs::directory_iterator(dir, ec); !ec && it != fs::directory_iterator(); it.increment(ec)) {
      const std::string file = it->path().filename().string();
      if (file.size() <= prefix.size() || file.compare(0, prefix.size(), prefix) != 0) continue;
      const std::string name = file.substr(prefix.size());
      const bool seen = std::any_of(found.begin(), found.end(), [&](const Tool& t) { return t.name == name; });
      if (!seen && plain_name(name) && is_executable_file(it->path())) found.push_back({name, it->path()});
    }
  }
  std::sort(found.begin(), found.end(), [](const Tool& a, const Tool& b) { return a.name < b.name; });
  return found;
}

std::string where_tools_are_looked_for(const std::string& name) {
  std::string path;
  for (const auto& d : path_directories()) path += (path.empty() ? "" : ":") + d.string();
  const fs::path own = own_directory();
  return "no " + (kPrefix + name) + " beside vita (" + (own.empty() ? "its folder unknown" : own.string()) +
         ") or on PATH (" + (path.empty() ? "empty" : path) + ")";
}

int exec_tool(const Tool& tool, const Args& args) {
  std::vector<std::string> argv_text;
  argv_text.push_back(tool.path.string());
  argv_text.insert(argv_text.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_text) argv.push_back(a.data());
  argv.push_back(nullptr);
  // A signal mask and an ignored SIGPIPE survive exec: the tool starts as any program does,
  // and blocks what it needs itself.
  core::unblock_stop_signals();
  ::execv(tool.path.c_str(), argv.data());
  std::cerr << "vita: cannot run " << tool.path.string() << ": " << std::strerror(errno) << "\n";
  return 126;  // the shell's code for a command found but not runnable
}

}  // namespace vita::cli
