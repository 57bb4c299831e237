// Installing the build to a prefix and building an out-of-tree project against it, as a
// third party does: shared by the install tests of examples/.
#pragma once

#include <catch2/catch.hpp>
#include <vita_test/process.hpp>

#include <filesystem>
#include <fstream>
#include <map>
#include <string>

namespace vita::test::install {

namespace fs = std::filesystem;

// The main build's CMakeCache entries: its own tools, so the example is built with the same
// compiler (the plugin must match the host's C++ library) and the same generator.
inline std::map<std::string, std::string> build_cache() {
  std::map<std::string, std::string> cache;
  std::ifstream in(fs::path(VITA_BINARY_DIR) / "CMakeCache.txt");
  REQUIRE(in.good());
  for (std::string line; std::getline(in, line);) {
    const auto colon = line.find(':');
    const auto eq = line.find('=');
    if (line.empty() || line[0] == '#' || line[0] == '/' || colon == std::string::npos || eq == std::string::npos ||
        colon > eq)
      continue;
    cache[line.substr(0, colon)] = line.substr(eq + 1);
  }
  return cache;
}

inline std::string cmake_of(std::map<std::string, std::string>& cache) {
  return cache.count("CMAKE_COMMAND") ? cache["CMAKE_COMMAND"] : "cmake";
}

// `cmake --install` of the main build to `prefix`, as a package manager would.
inline void install_to(const fs::path& prefix) {
  auto cache = build_cache();
  const CommandResult r = run_command(shell_quote(cmake_of(cache)) + " --install " + shell_quote(VITA_BINARY_DIR) +
                                      " --prefix " + shell_quote(prefix.string()));
  INFO(r.out);
  REQUIRE(r.status == 0);
}

// Configures `source` into `into` with nothing but the installed `prefix`, and builds it.
inline void configure_and_build(const fs::path& source, const fs::path& into, const fs::path& prefix) {
  auto cache = build_cache();
  const std::string cmake = shell_quote(cmake_of(cache));
  std::string configure = cmake + " -S " + shell_quote(source.string()) + " -B " + shell_quote(into.string()) +
                          " -DCMAKE_PREFIX_PATH=" + shell_quote(prefix.string());
  for (const char* key : {"CMAKE_GENERATOR", "CMAKE_MAKE_PROGRAM", "CMAKE_CXX_COMPILER", "CMAKE_CXX_COMPILER_LAUNCHER"})
    if (cache.count(key) && !cache[key].empty())
      configure += std::string(key == std::string("CMAKE_GENERATOR") ? " -G " : " -D" + std::string(key) + "=") +
                   shell_quote(cache[key]);
  const CommandResult c = run_command(configure);
  INFO(c.out);
  REQUIRE(c.status == 0);
  const CommandResult b = run_command(cmake + " --build " + shell_quote(into.string()));
  INFO(b.out);
  REQUIRE(b.status == 0);
}

}  // namespace vita::test::install
