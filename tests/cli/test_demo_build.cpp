// The README's first command builds only the `vita_demo` target (the CLI and the plugins of
// the demo pipeline), so these tests hold that target's plugin list to what the pipeline
// really loads: a plugin missing from the list would break the demo on a fresh machine, and
// an extra one would make every first run wait for it.
#include <vita/core/pipeline_loader.hpp>
#include <vita_test/process.hpp>
#include <vita_test/records.hpp>
#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>

#include <filesystem>
#include <set>
#include <sstream>

using vita::test::read_json;
using vita::test::run_command;
using vita::test::shell_quote;
using vita::test::TempDir;
using Catch::Contains;
namespace fs = std::filesystem;

namespace {

std::set<std::string> demo_target_plugins() {
  std::set<std::string> names;
  std::istringstream list(VITA_DEMO_PLUGINS);
  for (std::string name; list >> name;) names.insert(name);
  return names;
}

const fs::path kDemoPipeline = fs::path(VITA_SOURCE_DIR) / VITA_DEMO_PIPELINE;

}  // namespace

TEST_CASE("the vita_demo target builds exactly the plugins the demo pipeline loads", "[cli][demo]") {
  const auto loaded = vita::core::load_pipeline(kDemoPipeline);
  INFO(kDemoPipeline.string());
  REQUIRE(loaded.ok());
  std::set<std::string> needed(loaded.spec.leaf_plugins.begin(), loaded.spec.leaf_plugins.end());
  for (const auto& node : loaded.spec.nodes) needed.insert(node.plugin);
  REQUIRE_FALSE(needed.empty());
  CHECK(demo_target_plugins() == needed);
}

TEST_CASE("the demo session runs to its closing line with only the vita_demo target's files", "[cli][demo]") {
  // An install-shaped copy: bin/vita finds plugins only in ../lib/vita/plugins, which holds
  // the demo target's plugins, and ../share/vita their data folders, and nothing else.
  TempDir dir;
  const fs::path build(VITA_BINARY_DIR);
  const fs::path plugins_out = dir.path() / "lib" / "vita" / "plugins";
  fs::create_directories(dir.path() / "bin");
  fs::create_directories(plugins_out);
  fs::copy_file(VITA_EXE, dir.path() / "bin" / "vita");
  fs::permissions(dir.path() / "bin" / "vita", fs::perms::owner_all, fs::perm_options::add);
  for (const auto& name : demo_target_plugins()) {
    const fs::path library = fs::path(VITA_PLUGIN_DIR) / ("vita-" + name + ".so");
    INFO(library.string());
    REQUIRE(fs::exists(library));
    fs::copy_file(library, plugins_out / library.filename());
    const fs::path data = build / "share" / "vita" / name;  // e.g. language.template/afinn-165.json
    if (fs::is_directory(data)) {
      fs::create_directories(dir.path() / "share" / "vita");
      fs::copy(data, dir.path() / "share" / "vita" / name, fs::copy_options::recursive);
    }
  }
  for (const auto& entry : fs::directory_iterator(build / "lib")) {
    if (entry.path().filename().string().rfind("libvita_sdk.so", 0) == 0)
      fs::copy(entry.path(), dir.path() / "lib" / entry.path().filename(), fs::copy_options::copy_symlinks);
  }

  const auto answers = dir.write("answers.txt", vita::test::kEightAnswers);
  // Run from the copy's folder: the record and the coachee's model go under it.
  const auto records = dir.path() / "records";
  const auto r =
      run_command("cd " + shell_quote(dir.path().string()) + " && env VITA_PLUGIN_PATH= bin/vita run " +
                  shell_quote(kDemoPipeline.string()) + " --coachee D01 --week 1 < " + shell_quote(answers.string()));
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Contains("coach: Hello"));

  std::vector<fs::path> sessions;
  for (const auto& e : fs::directory_iterator(records / "D01")) sessions.push_back(e.path());
  REQUIRE(sessions.size() == 1);
  const auto meta = read_json(sessions[0] / "session.json");
  CHECK(meta["end_reason"] == "completed");
  CHECK(fs::exists(dir.path() / "models" / "D01.json"));
}
