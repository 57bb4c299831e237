// Reads a pipeline file with its includes into a PipelineSpec. Syntax and structure errors
// (TOML syntax, unknown or mistyped keys of the file format, bad wiring strings, duplicate
// ids, missing or recursive includes) are collected, all of them, with file:line:column.
// Contract checks (plugins, parameters, port types) are validate()'s job.
#pragma once

#include <vita/core/pipeline_spec.hpp>

#include <filesystem>
#include <string>
#include <vector>

namespace vita::core {

struct LoadResult {
  PipelineSpec spec;
  Diagnostics errors;
  bool ok() const { return errors.empty(); }
};

// `overrides` are --set arguments: "node_id.param=value", "pipeline.key=value" or
// "blackboard.key=value"; the value is read as a TOML value, or as a bare string when it is
// not one ("--set coach.voice=slt").
LoadResult load_pipeline(const std::filesystem::path& file, const std::vector<std::string>& overrides = {});

// Where `include = ["vita:<path>"]` looks for <path>, in order: the folders of
// VITA_CONFIG_PATH (colon-separated), then the shipped configs installed with this program
// (<exe>/../share/vita/configs; the build tree has a copy at the same place).
std::vector<std::filesystem::path> installed_config_dirs();

}  // namespace vita::core
