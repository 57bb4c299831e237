// `include = ["vita:<path>"]`: a lab's own pipeline includes the configs shipped with VITA,
// from VITA_CONFIG_PATH's folders, then from <exe>/../share/vita/configs.
#include "../plugin/test_helpers.hpp"
#include "config_helpers.hpp"

#include <vita/core/pipeline_loader.hpp>

#include <catch2/catch.hpp>

#include <algorithm>

using vita::core::load_pipeline;
using vita::test::ScopedEnv;
using vita::test::TempDir;
namespace fs = std::filesystem;

namespace {

bool has_node(const vita::core::PipelineSpec& spec, const std::string& id) {
  return std::any_of(spec.nodes.begin(), spec.nodes.end(), [&](const auto& n) { return n.id == id; });
}

}  // namespace

TEST_CASE("vita: includes come from VITA_CONFIG_PATH's folders in order, then the installed configs",
          "[config][loader]") {
  TempDir first, second, lab;
  // A shipped pipeline that includes its neighbours by relative path, as configs/ does.
  second.write("pipelines/p.toml", "include = [\"../parts/nodes.toml\"]\n[pipeline]\nname = \"second\"\n");
  second.write("parts/nodes.toml", "[[node]]\nid = \"shipped\"\nplugin = \"test.counter\"\n");
  first.write("robots/r.toml", "[[node]]\nid = \"robot\"\nplugin = \"test.counter\"\n");
  second.write("robots/r.toml", "[[node]]\nid = \"other_robot\"\nplugin = \"test.counter\"\n");
  const auto file = lab.write("lab.toml",
                              "include = [\"vita:pipelines/p.toml\", \"vita:robots/r.toml\", \"mine.toml\"]\n"
                              "[pipeline]\nname = \"lab\"\n");
  lab.write("mine.toml", "[[node]]\nid = \"mine\"\nplugin = \"test.counter\"\n");

  ScopedEnv env("VITA_CONFIG_PATH", first.path().string() + "::" + second.path().string());
  CHECK(vita::core::installed_config_dirs().size() == 3);
  const auto r = load_pipeline(file);
  INFO(vita::test::dump(r.errors));
  REQUIRE(r.ok());
  CHECK(r.spec.name == "lab");
  CHECK(has_node(r.spec, "shipped"));  // ../parts/nodes.toml, relative to the shipped file
  CHECK(has_node(r.spec, "robot"));    // the first folder that has robots/r.toml
  CHECK_FALSE(has_node(r.spec, "other_robot"));
  CHECK(has_node(r.spec, "mine"));
}

TEST_CASE("a vita: include that is missing or leaves the configs folder is an error at its line", "[config][loader]") {
  TempDir shipped, lab;
  shipped.write("robots/r.toml", "");
  const auto file = lab.write("lab.toml",
                              "include = [\n  \"vita:robots/gone.toml\",\n  \"vita:../robots/r.toml\",\n"
                              "  \"vita:\",\n]\n");
  ScopedEnv env("VITA_CONFIG_PATH", shipped.path().string());
  const auto r = load_pipeline(file);
  CHECK(r.errors.size() == 3);
  CHECK_DIAG(r.errors, "include[0]", "lab.toml", 2, "\"vita:robots/gone.toml\" not found in the installed configs");
  CHECK_DIAG(r.errors, "include[0]", "lab.toml", 2, shipped.path().string());
  CHECK_DIAG(r.errors, "include[0]", "lab.toml", 2, "VITA_CONFIG_PATH");
  CHECK_DIAG(r.errors, "include[1]", "lab.toml", 3, "may not leave the configs folder");
  CHECK_DIAG(r.errors, "include[2]", "lab.toml", 4, "expected a file after \"vita:\"");
}

TEST_CASE("a lab pipeline includes a shipped pipeline from the configs beside the program", "[config][loader]") {
  // Test programs run from <build>/bin like `vita`; the build tree's copy of configs/ is
  // where an install has it.
  ScopedEnv env("VITA_CONFIG_PATH", std::nullopt);
  const fs::path installed = fs::path(VITA_BINARY_DIR) / "share" / "vita" / "configs";
  REQUIRE(vita::core::installed_config_dirs() == std::vector<fs::path>{installed});
  TempDir lab;
  const auto file = lab.write("lab.toml",
                              "include = [\"vita:pipelines/console.toml\"]\n"
                              "[pipeline]\nname = \"lab-console\"\n[blackboard]\nweek = 3\n");
  const auto r = load_pipeline(file);
  INFO(vita::test::dump(r.errors));
  REQUIRE(r.ok());
  CHECK(r.spec.name == "lab-console");
  CHECK(r.spec.blackboard.at("week") == 3);
  CHECK(has_node(r.spec, "session"));
  CHECK(has_node(r.spec, "language"));
  // Every file but the lab's own came from the installed copy.
  for (const auto& f : r.spec.files)
    if (f != fs::canonical(file)) CHECK(f.string().rfind(fs::weakly_canonical(installed).string(), 0) == 0);
}
