// Helpers for runtime tests: write a pipeline file into a fresh directory, load, validate and
// run it with the fixture plugins, and read back the files the fixtures write.
#pragma once

#include <vita/core/pipeline_loader.hpp>
#include <vita/core/plugin_registry.hpp>
#include <vita/core/runtime.hpp>
#include <vita/core/validator.hpp>

#include <catch2/catch.hpp>
#include <vita_test/temp_dir.hpp>

#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

namespace vita_test {

namespace fs = std::filesystem;

using vita::test::TempDir;

// A [pipeline] header that finds the fixture plugins.
inline std::string pipeline_header(const std::string& name, const std::string& transport = "inproc",
                                   const std::string& extra = "") {
  return "[pipeline]\nname = \"" + name + "\"\ntransport = \"" + transport + "\"\nplugin_paths = [\"" +
         std::string(VITA_TEST_PLUGIN_DIR) + "\"]\nlog_level = \"warn\"\n" + extra + "\n";
}

// A [pipeline] header that finds the real plugins of this build (inproc, warnings only).
inline std::string real_plugins_header(const std::string& name) {
  return "[pipeline]\nname = \"" + name + "\"\ntransport = \"inproc\"\nplugin_paths = [\"" +
         std::string(VITA_PLUGIN_DIR) + "\"]\nlog_level = \"warn\"\n";
}

// test.counter "src" (with `counter_params`, TOML inline-table contents) feeding test.sink
// "sink", which logs to `sink_log`.
inline std::string counter_to_sink(const std::string& header, const std::string& counter_params,
                                   const fs::path& sink_log) {
  return header + R"(
[[node]]
id = "src"
plugin = "test.counter"
params = { )" +
         counter_params + R"( }

[[node]]
id = "sink"
plugin = "test.sink"
params = { log_file = ")" +
         sink_log.string() + R"(" }
inputs = { in = { from = "src/out", queue = 1000 } }
)";
}

inline std::unique_ptr<vita::core::Runtime> make_runtime(const fs::path& file,
                                                         const std::vector<std::string>& overrides = {}) {
  auto loaded = vita::core::load_pipeline(file, overrides);
  for (const auto& e : loaded.errors) UNSCOPED_INFO(e.str());
  REQUIRE(loaded.ok());
  vita::core::PluginRegistry registry(loaded.spec.plugin_paths);
  auto validated = vita::core::validate(loaded.spec, registry);
  for (const auto& e : validated.errors) UNSCOPED_INFO(e.str());
  REQUIRE(validated.ok());
  return std::make_unique<vita::core::Runtime>(std::move(loaded.spec), std::move(validated));
}

inline std::vector<std::string> read_lines(const fs::path& file) {
  std::ifstream in(file);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

// test.sink log lines: "n seq dropped_before type blob_bytes", then "stopped <count>".
struct SinkLine {
  long long n = 0;
  unsigned long long seq = 0;
  unsigned long long dropped_before = 0;
  std::string type;
  std::size_t blob_bytes = 0;
};

inline std::vector<SinkLine> read_sink(const fs::path& file, bool* stopped = nullptr) {
  std::vector<SinkLine> out;
  if (stopped) *stopped = false;
  for (const auto& line : read_lines(file)) {
    if (line.rfind("stopped", 0) == 0) {
      if (stopped) *stopped = true;
      continue;
    }
    std::istringstream s(line);
    SinkLine l;
    s >> l.n >> l.seq >> l.dropped_before >> l.type >> l.blob_bytes;
    out.push_back(l);
  }
  return out;
}

}  // namespace vita_test
