// Choosing the robot by name: `include = ["../robots/{robot}.toml"]` takes the robot from
// `[pipeline] robot` (of the file or of one including it) or from `--set pipeline.robot=NAME`
// (vita run --robot NAME), so a lab swaps the robot with one line or one option, and a wrong
// name is an error naming where it was set and the robots there are.
#include "../plugin/test_helpers.hpp"
#include "config_helpers.hpp"

#include <vita/core/pipeline_loader.hpp>

#include <catch2/catch.hpp>

using vita::core::load_pipeline;
using vita::test::ScopedEnv;
using vita::test::TempDir;
namespace fs = std::filesystem;

namespace {

std::string quoted(const fs::path& p) { return nlohmann::json(p.string()).dump(); }

std::string plugin_of(const vita::core::PipelineSpec& spec, const std::string& id) {
  const auto* n = spec.find_node(id);
  return n ? n->plugin : "(no node " + id + ")";
}

// configs/-like folders: two robot files and a pipeline that includes one by name.
struct Configs {
  TempDir dir;
  fs::path pipeline;
  explicit Configs(const std::string& pipeline_text) {
    dir.write("robots/alpha.toml", "[[node]]\nid = \"robot\"\nplugin = \"test.counter\"\n");
    dir.write("robots/beta.toml", "[[node]]\nid = \"robot\"\nplugin = \"test.sink\"\n");
    dir.write("robots/notes.txt", "not a robot file\n");
    pipeline = dir.write("pipelines/p.toml", pipeline_text);
  }
};

const std::string kByName =
    "include = [\"../robots/{robot}.toml\"]\n"
    "\n"
    "[pipeline]\n"
    "robot = \"alpha\"\n";

}  // namespace

TEST_CASE("{robot} in an include is the file's [pipeline] robot", "[config][loader][robot]") {
  Configs c(kByName);
  const auto r = load_pipeline(c.pipeline);
  INFO(vita::test::dump(r.errors));
  REQUIRE(r.ok());
  CHECK(plugin_of(r.spec, "robot") == "test.counter");
}

TEST_CASE("another robot is chosen by --set pipeline.robot or by an including file", "[config][loader][robot]") {
  Configs c(kByName);
  SECTION("--set, over every file") {
    const auto r = load_pipeline(c.pipeline, {"pipeline.robot=beta"});
    INFO(vita::test::dump(r.errors));
    REQUIRE(r.ok());
    CHECK(plugin_of(r.spec, "robot") == "test.sink");
  }
  SECTION("a quoted --set value is the same name") {
    const auto r = load_pipeline(c.pipeline, {"pipeline.robot=\"beta\""});
    INFO(vita::test::dump(r.errors));
    REQUIRE(r.ok());
    CHECK(plugin_of(r.spec, "robot") == "test.sink");
  }
  SECTION("a lab's file that includes the pipeline, as its [pipeline] overrides the included one's") {
    TempDir lab;
    const auto file = lab.write("lab.toml", "include = [" + quoted(c.pipeline) + "]\n[pipeline]\nrobot = \"beta\"\n");
    const auto r = load_pipeline(file);
    INFO(vita::test::dump(r.errors));
    REQUIRE(r.ok());
    CHECK(plugin_of(r.spec, "robot") == "test.sink");
  }
  SECTION("a shipped pipeline included with vita:, its robot chosen by the lab") {
    TempDir lab;
    ScopedEnv env("VITA_CONFIG_PATH", c.dir.path().string());
    const auto file = lab.write("lab.toml", "include = [\"vita:pipelines/p.toml\"]\n[pipeline]\nrobot = \"beta\"\n");
    const auto r = load_pipeline(file);
    INFO(vita::test::dump(r.errors));
    REQUIRE(r.ok());
    CHECK(plugin_of(r.spec, "robot") == "test.sink");
  }
}

TEST_CASE("a vita: include takes {robot} too, and lists the robots of every folder", "[config][loader][robot]") {
  TempDir first, second, lab;
  first.write("robots/alpha.toml", "[[node]]\nid = \"robot\"\nplugin = \"test.counter\"\n");
  second.write("robots/beta.toml", "[[node]]\nid = \"robot\"\nplugin = \"test.sink\"\n");
  ScopedEnv env("VITA_CONFIG_PATH", first.path().string() + ":" + second.path().string());
  const auto file = lab.write("lab.toml", "include = [\"vita:robots/{robot}.toml\"]\n[pipeline]\nrobot = \"beta\"\n");
  const auto found = load_pipeline(file);
  INFO(vita::test::dump(found.errors));
  REQUIRE(found.ok());
  CHECK(plugin_of(found.spec, "robot") == "test.sink");

  const auto missing = load_pipeline(file, {"pipeline.robot=gamma"});
  REQUIRE(missing.errors.size() == 1);
  const auto& e = missing.errors[0];
  CHECK(e.key == "pipeline.robot");
  CHECK(e.loc.file == "--set pipeline.robot=gamma");
  CHECK_THAT(e.message, Catch::Contains("unknown robot \"gamma\"") && Catch::Contains("\"vita:robots/{robot}.toml\"") &&
                            Catch::Contains("robots: alpha, beta"));
}

TEST_CASE("an unknown robot is an error at the value, naming the include and the robots there",
          "[config][loader][robot]") {
  Configs c("include = [\"../robots/{robot}.toml\"]\n\n[pipeline]\nrobot = \"gamma\"\n");
  SECTION("set in the file") {
    const auto r = load_pipeline(c.pipeline);
    REQUIRE(r.errors.size() == 1);
    CHECK_DIAG(r.errors, "pipeline.robot", "pipelines/p.toml", 4, "unknown robot \"gamma\"");
    CHECK_DIAG(r.errors, "pipeline.robot", "pipelines/p.toml", 4, "included at " + c.pipeline.string() + ":1");
    CHECK_DIAG(r.errors, "pipeline.robot", "pipelines/p.toml", 4, "as \"../robots/{robot}.toml\"");
    CHECK_DIAG(r.errors, "pipeline.robot", "pipelines/p.toml", 4, (c.dir / "robots" / "gamma.toml").string());
    // The robot files beside it, by name; notes.txt is none.
    CHECK_DIAG(r.errors, "pipeline.robot", "pipelines/p.toml", 4, "robots: alpha, beta");
  }
  SECTION("set by --set, which the error quotes") {
    const auto r = load_pipeline(c.pipeline, {"pipeline.robot=qtrobott"});
    REQUIRE(r.errors.size() == 1);
    CHECK(r.errors[0].str().rfind("--set pipeline.robot=qtrobott: error: pipeline.robot: unknown robot \"qtrobott\"",
                                  0) == 0);
    CHECK_THAT(r.errors[0].message, Catch::Contains("robots: alpha, beta"));
  }
}

TEST_CASE("a {robot} include with no robot chosen is an error at the include", "[config][loader][robot]") {
  Configs c("include = [\n  \"../robots/{robot}.toml\",\n]\n");
  const auto r = load_pipeline(c.pipeline);
  REQUIRE(r.errors.size() == 1);
  CHECK_DIAG(r.errors, "include[0]", "pipelines/p.toml", 2, "\"../robots/{robot}.toml\" needs a robot");
  CHECK_DIAG(r.errors, "include[0]", "pipelines/p.toml", 2, "[pipeline] robot = ");
  CHECK_DIAG(r.errors, "include[0]", "pipelines/p.toml", 2, "--set pipeline.robot=NAME");
  CHECK_DIAG(r.errors, "include[0]", "pipelines/p.toml", 2, "robots: alpha, beta");
}

TEST_CASE("a robot chosen where no include uses {robot} is an error, not a silent no-op", "[config][loader][robot]") {
  // The pipeline names its robot file directly: choosing another must not look as if it worked.
  Configs c("include = [\"../robots/alpha.toml\"]\n\n[pipeline]\nname = \"p\"\n");
  SECTION("by --set") {
    const auto r = load_pipeline(c.pipeline, {"pipeline.robot=beta"});
    REQUIRE(r.errors.size() == 1);
    CHECK(r.errors[0].loc.file == "--set pipeline.robot=beta");
    CHECK(r.errors[0].key == "pipeline.robot");
    CHECK_THAT(r.errors[0].message, Catch::Contains("no include uses {robot}"));
  }
  SECTION("in a file") {
    TempDir lab;
    const auto file = lab.write("lab.toml", "include = [" + quoted(c.pipeline) + "]\n[pipeline]\nrobot = \"beta\"\n");
    const auto r = load_pipeline(file);
    REQUIRE(r.errors.size() == 1);
    CHECK_DIAG(r.errors, "pipeline.robot", "lab.toml", 3, "no include uses {robot}");
  }
}

TEST_CASE("a robot is a name, and {robot} stands only in a file name", "[config][loader][robot]") {
  SECTION("a path as the robot, in the file or by --set") {
    Configs c("include = [\"../robots/{robot}.toml\"]\n\n[pipeline]\nrobot = \"../pipelines/p\"\n");
    const auto r = load_pipeline(c.pipeline);
    REQUIRE(r.errors.size() == 1);
    CHECK_DIAG(r.errors, "pipeline.robot", "pipelines/p.toml", 4, "expected a robot name");
    const auto set = load_pipeline(c.pipeline, {"pipeline.robot=../../etc/passwd"});
    INFO(vita::test::dump(set.errors));
    CHECK(vita::test::with_key(set.errors, "pipeline.robot") != nullptr);
    for (const auto& e : set.errors) CHECK_THAT(e.message, !Catch::Contains("unknown robot"));
  }
  SECTION("an unknown placeholder, or {robot} in a folder") {
    Configs c(
        "include = [\n  \"../robots/{robt}.toml\",\n  \"../{robot}/x.toml\",\n]\n\n[pipeline]\nrobot = \"alpha\"\n");
    const auto r = load_pipeline(c.pipeline);
    CHECK_DIAG(r.errors, "include[0]", "pipelines/p.toml", 2, "unknown placeholder \"{robt}\"");
    CHECK_DIAG(r.errors, "include[1]", "pipelines/p.toml", 3, "{robot} may only stand in the file name");
  }
}
